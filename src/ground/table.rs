//! `stencil status`'s table: one line per daemon heard.

use super::Row;

const HEADER: [&str; 10] = ["slot", "sysid", "model", "seq", "phase", "link", "age_s", "|F|", "chi_i", "X"];

fn line(cells: &[String]) -> String {
    let widths = [4, 5, 7, 5, 11, 5, 8, 8, 9, 9];
    cells.iter().zip(widths).map(|(c, w)| format!("{c:>w$}")).collect::<Vec<_>>().join(" ")
}

/// The table for `rows` of a swarm whose roster is `roster` (slot = position in it).
pub fn render(rows: &[Row], roster: &[u8]) -> String {
    let f = |v: Option<f32>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let mut out = vec![line(&HEADER.map(String::from))];
    for r in rows {
        let slot = roster.iter().position(|&id| id == r.sysid).map_or("?".into(), |s| s.to_string());
        out.push(line(&[
            slot,
            r.sysid.to_string(),
            r.model.clone().unwrap_or("-".into()),
            r.model_seq.map_or("-".into(), |s| s.to_string()),
            format!("{}{}", r.phase.as_deref().unwrap_or("-"), if r.holding { "*" } else { "" }),
            if r.fcu_link { "up" } else { "down" }.into(),
            r.position_age_s.map_or("-".into(), |a| format!("{a:.2}")),
            f(r.force),
            f(r.chi),
            f(r.x),
        ]));
    }
    let silent: Vec<String> =
        roster.iter().filter(|id| !rows.iter().any(|r| r.sysid == **id)).map(|id| id.to_string()).collect();
    out.push(format!(
        "{} of {} daemons heard (* = holding: force cannot be computed or own position refused){}",
        rows.len(),
        roster.len(),
        if silent.is_empty() { String::new() } else { format!("; silent: {}", silent.join(", ")) }
    ));
    out.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_names_slots_and_silent_daemons() {
        let rows = vec![Row { sysid: 12, model: Some("rigid".into()), model_seq: Some(3), ..Default::default() }];
        let t = render(&rows, &[11, 12, 13]);
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[1].trim_start().starts_with("1    12   rigid     3"), "{}", lines[1]);
        assert!(lines[2].ends_with(
            "1 of 3 daemons heard (* = holding: force cannot be computed or own position refused); silent: 11, 13"
        ));
    }
}
