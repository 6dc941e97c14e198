//! `stencil status`'s table: one line per daemon heard, every number with its unit in the
//! header.

use super::Row;

/// Column headers (units after the underscore; m² for χ and X) and widths.
const COLUMNS: [(&str, usize); 16] = [
    ("slot", 4),
    ("sysid", 5),
    ("model", 6),
    ("seq", 5),
    ("phase", 11),
    ("link", 4),
    ("fcu_mode", 12),
    ("north_m", 8),
    ("east_m", 8),
    ("alt_m", 6),
    ("age_s", 6),
    ("batt_V", 6),
    ("batt_%", 6),
    ("|F|_m/s²", 9),
    ("chi_m²", 9),
    ("X_m²", 9),
];

fn line(cells: &[String]) -> String {
    cells.iter().zip(COLUMNS).map(|(c, (_, w))| format!("{c:>w$}")).collect::<Vec<_>>().join(" ")
}

fn num(v: Option<f32>, decimals: usize) -> String {
    v.filter(|v| v.is_finite()).map_or("-".to_string(), |v| format!("{v:.decimals$}"))
}

/// The table for `rows` of a swarm whose roster is `roster` (slot = position in it).
pub fn render(rows: &[Row], roster: &[u8]) -> String {
    let mut out = vec![line(&COLUMNS.map(|(h, _)| h.to_string()))];
    for r in rows {
        let slot = roster.iter().position(|&id| id == r.sysid).map_or("?".into(), |s| s.to_string());
        let p = |i: usize| r.position.map(|p| p[i]);
        out.push(line(&[
            slot,
            r.sysid.to_string(),
            r.model.clone().unwrap_or("-".into()),
            r.model_seq.map_or("-".into(), |s| s.to_string()),
            format!("{}{}", r.phase.as_deref().unwrap_or("-"), if r.holding { "*" } else { "" }),
            if r.fcu_link { "up" } else { "down" }.into(),
            r.autopilot_mode.clone().unwrap_or("-".into()),
            num(p(0), 2),
            num(p(1), 2),
            num(r.altitude_m, 2),
            r.position_age_s.map_or("-".into(), |a| format!("{a:.2}")),
            num(r.battery_v, 2),
            r.battery_pct.map_or("-".into(), |p| p.to_string()),
            num(r.force, 4),
            num(r.chi, 4),
            num(r.x, 4),
        ]));
    }
    let silent: Vec<String> =
        roster.iter().filter(|id| !rows.iter().any(|r| r.sysid == **id)).map(|id| id.to_string()).collect();
    out.push(format!(
        "{} of {} daemons heard (* = holding: force cannot be computed or own position refused; \
         north/east/alt in the swarm frame, alt above its origin){}",
        rows.len(),
        roster.len(),
        if silent.is_empty() { String::new() } else { format!("; silent: {}", silent.join(", ")) }
    ));
    let refusals: Vec<String> =
        rows.iter().filter_map(|r| r.refusal.as_ref().map(|t| format!("  {}: {t}", r.sysid))).collect();
    if !refusals.is_empty() {
        out.push("autopilot refusals:".into());
        out.extend(refusals);
    }
    out.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_names_slots_units_and_silent_daemons() {
        let rows = vec![Row {
            sysid: 12,
            model: Some("rigid".into()),
            model_seq: Some(3),
            position: Some([1.5, -2.25, -6.0]),
            altitude_m: Some(6.0),
            autopilot_mode: Some("AUTO.LOITER".into()),
            battery_v: Some(16.05),
            battery_pct: Some(93),
            ..Default::default()
        }];
        let t = render(&rows, &[11, 12, 13]);
        let lines: Vec<&str> = t.lines().collect();
        for unit in ["north_m", "alt_m", "age_s", "batt_V", "batt_%", "|F|_m/s²", "chi_m²", "X_m²"] {
            assert!(lines[0].contains(unit), "{unit} in {}", lines[0]);
        }
        let cells: Vec<&str> = lines[1].split_whitespace().collect();
        assert_eq!(
            cells,
            [
                "1",
                "12",
                "rigid",
                "3",
                "-",
                "down",
                "AUTO.LOITER",
                "1.50",
                "-2.25",
                "6.00",
                "-",
                "16.05",
                "93",
                "-",
                "-",
                "-"
            ]
        );
        assert!(lines[2].starts_with("1 of 3 daemons heard") && lines[2].ends_with("; silent: 11, 13"), "{}", lines[2]);
    }
}
