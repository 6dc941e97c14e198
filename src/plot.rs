//! The pictures' common parts (plotters), for `stencil analyze` and for `stencil-sim`'s demo,
//! experiments and regime map: a figure drawn once as SVG and once as PNG beside it (drawn
//! again without text when no font loads), the log-axis time chart with its legend and switch
//! markers, equal-aspect ranges, and the diverging colour map with its bar.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// What drawing a picture can fail with (plotters' errors, boxed: they are typed by backend).
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// The series colours (matplotlib's first five, and a grey).
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const GREY: RGBColor = RGBColor(120, 120, 120);

/// A picture that can be drawn on any backend (SVG and PNG from the same code).
pub trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;

    /// The picture without any text, for a machine where no sans-serif font loads (text needs
    /// one through fontconfig). A figure that cannot do without its text keeps the default,
    /// which draws it as usual (and so fails again, with the font's error).
    fn draw_without_text<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        self.draw(root)
    }
}

/// Draws `figure` on a white `size` (pixels) as the SVG `path` and as a PNG of the same name
/// beside it; if the SVG cannot be drawn with text, both are drawn without it (a warning says so).
pub fn svg_and_png(path: &Path, size: (u32, u32), figure: &impl Figure) -> DrawResult {
    let text = on_white(SVGBackend::new(path, size), |root| figure.draw(root)).is_ok();
    let png = path.with_extension("png");
    if text {
        return on_white(BitMapBackend::new(&png, size), |root| figure.draw(root));
    }
    tracing::warn!(path = %path.display(), "no usable font: drawing without text");
    on_white(SVGBackend::new(path, size), |root| figure.draw_without_text(root))?;
    on_white(BitMapBackend::new(&png, size), |root| figure.draw_without_text(root))
}

/// Fills `backend` white, draws on it and writes it out.
fn on_white<DB: DrawingBackend>(backend: DB, draw: impl FnOnce(&DrawingArea<DB, Shift>) -> DrawResult) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let root = backend.into_drawing_area();
    root.fill(&WHITE)?;
    draw(&root)?;
    root.present()?;
    Ok(())
}

/// A tick label with three significant digits (log axes otherwise print 0.7000000000000001).
pub fn sig(v: &f64) -> String {
    if *v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// A chart of time (linear) against a log axis.
pub type TimeLogChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, LogCoord<f64>>>;

/// The axes of a time series on a log axis: `caption` on top, t over `t` right, the values over
/// `y` up (log), described by `x_desc` and `y_desc`, with three-digit tick labels.
pub fn time_log_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    caption: &str,
    (t, y): ((f64, f64), (f64, f64)),
    (x_desc, y_desc): (&str, &str),
) -> Result<TimeLogChart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut c = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t.0..t.1, (y.0..y.1).log_scale())?;
    c.configure_mesh().x_desc(x_desc).y_desc(y_desc).y_label_formatter(&sig).draw()?;
    Ok(c)
}

/// A line of `points` in `colour`, 2 px, with its entry in the legend.
pub fn labelled_line<'a, DB: DrawingBackend + 'a>(
    c: &mut TimeLogChart<'a, DB>,
    points: impl IntoIterator<Item = (f64, f64)>,
    colour: RGBColor,
    label: String,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    c.draw_series(LineSeries::new(points, colour.stroke_width(2)))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    Ok(())
}

/// A dashed black vertical line at `t` over `[lo, hi]` (a mode switch), in the legend when
/// `label` is given.
pub fn switch_marker<'a, DB: DrawingBackend + 'a>(
    c: &mut TimeLogChart<'a, DB>,
    t: f64,
    (lo, hi): (f64, f64),
    label: Option<String>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let s = c.draw_series(DashedLineSeries::new(vec![(t, lo), (t, hi)], 6, 4, BLACK.stroke_width(2)))?;
    if let Some(label) = label {
        s.label(label).legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    Ok(())
}

/// The legend in the upper left, boxed, over a nearly opaque white.
pub fn legend_upper_left<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    c: &mut ChartContext<'a, DB, CT>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.9))
        .draw()?;
    Ok(())
}

/// Equal-aspect ranges: the (east, north) box `b` stretched to the plotting area's pixel shape
/// `(w, h)`, so one metre is as long on both axes.
pub fn equal_aspect((e0, e1, n0, n1): (f64, f64, f64, f64), (w, h): (u32, u32)) -> (f64, f64, f64, f64) {
    let (ce, cn) = ((e0 + e1) / 2.0, (n0 + n1) / 2.0);
    let per_px = ((e1 - e0) / w.max(1) as f64).max((n1 - n0) / h.max(1) as f64);
    let (he, hn) = (per_px * w as f64 / 2.0, per_px * h as f64 / 2.0);
    (ce - he, ce + he, cn - hn, cn + hn)
}

/// Blue (negative) – white – red (positive) for `s` in [−1, 1].
pub fn diverging(s: f64) -> RGBColor {
    let s = s.clamp(-1.0, 1.0);
    if s > 0.0 {
        RGBColor(255, (255.0 * (1.0 - s)) as u8, (255.0 * (1.0 - s)) as u8)
    } else {
        RGBColor((255.0 * (1.0 + s)) as u8, (255.0 * (1.0 + s)) as u8, 255)
    }
}

/// The [`diverging`] map's colour bar on `area`: `max` red at the top, −`max` blue at the
/// bottom, its axis described by `desc`, `caption` above it.
pub fn colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, max: f64, desc: &str, caption: &str) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let max = if max > 0.0 { max } else { 1.0 };
    let mut bar = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(45)
        .margin_right(8)
        .y_label_area_size(0)
        .right_y_label_area_size(75)
        .caption(caption, ("sans-serif", 12))
        .build_cartesian_2d(0.0..1.0, -max..max)?;
    bar.configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_desc(desc)
        .y_labels(7)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()?;
    let steps = 100;
    bar.draw_series((0..steps).map(|k| {
        let (a, b) = (-max + 2.0 * max * k as f64 / steps as f64, -max + 2.0 * max * (k + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], diverging((a + b) / (2.0 * max)).filled())
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_gives_one_metre_the_same_pixels_on_both_axes() {
        let (e0, e1, n0, n1) = equal_aspect((0.0, 10.0, 0.0, 4.0), (400, 200));
        assert!(((e1 - e0) / 400.0 - (n1 - n0) / 200.0).abs() < 1e-12);
        assert!(e1 - e0 >= 10.0 && n1 - n0 >= 4.0, "the box still fits");
        assert!(((e0 + e1) / 2.0 - 5.0).abs() < 1e-12 && ((n0 + n1) / 2.0 - 2.0).abs() < 1e-12);
    }

    #[test]
    fn tick_labels_keep_three_significant_digits() {
        assert_eq!(sig(&0.7000000000000001), "0.700");
        assert_eq!(sig(&123.456), "123");
        assert_eq!(sig(&0.0), "0");
        assert_eq!(diverging(1.0), RGBColor(255, 0, 0));
        assert_eq!(diverging(-1.0), RGBColor(0, 0, 255));
        assert_eq!(diverging(0.0), RGBColor(255, 255, 255));
    }
}
