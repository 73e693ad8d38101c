//! Line charts for the experiment reports, drawn with `plotters` (the run
//! report's library): linear or log-10 y axis, lines and/or markers, a
//! legend, SVG viewable in any browser.

use plotters::coord::Shift;
use plotters::prelude::*;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    Markers,
    LineMarkers,
}

#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    /// `#rgb` or `#rrggbb`.
    pub color: &'static str,
    pub style: Style,
    pub points: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Default)]
pub struct Plot {
    pub title: String,
    pub subtitle: String,
    pub x_label: String,
    pub y_label: String,
    pub log_y: bool,
    /// Same scale on both axes (maps, top views).
    pub equal_axes: bool,
    pub series: Vec<Series>,
}

const W: u32 = 900;
const H: u32 = 520;
/// The legend's column on the right, px.
const LEGEND_W: u32 = 190;

/// `#rgb` / `#rrggbb` as a colour (black for anything else).
fn rgb(hex: &str) -> RGBColor {
    let h = hex.trim_start_matches('#');
    let digit = |i: usize, n: usize| u8::from_str_radix(h.get(i..i + n)?, 16).ok();
    let c = match h.len() {
        3 => (|| Some((digit(0, 1)? * 17, digit(1, 1)? * 17, digit(2, 1)? * 17)))(),
        6 => (|| Some((digit(0, 2)?, digit(2, 2)?, digit(4, 2)?)))(),
        _ => None,
    };
    c.map_or(BLACK, |(r, g, b)| RGBColor(r, g, b))
}

/// The range of `v`, widened a little (and to at least `min_span`).
fn span(v: impl Iterator<Item = f64>, min_span: f64) -> Option<(f64, f64)> {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let pad = ((hi - lo) * 0.05).max(min_span / 2.0);
    Some((lo - pad, hi + pad))
}

impl Plot {
    /// The points that can be drawn (finite; positive on a log axis).
    fn drawable(&self, s: &Series) -> Vec<(f64, f64)> {
        s.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite() && (!self.log_y || p.1 > 0.0)).collect()
    }

    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let all: Vec<(f64, f64)> = self.series.iter().flat_map(|s| self.drawable(s)).collect();
        let mut svg = String::new();
        let drawn = (|| -> Result<(), Box<dyn std::error::Error>> {
            let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
            root.fill(&WHITE)?;
            let root = root.titled(&self.title, ("sans-serif", 16))?;
            let (sub, plot_area) = root.split_vertically(20);
            let grey = TextStyle::from(("sans-serif", 12).into_font()).color(&RGBColor(85, 85, 85));
            sub.draw_text(&self.subtitle, &grey, (90, 2))?;
            match (span(all.iter().map(|p| p.0), 1e-9), self.y_range(&all)) {
                (Some(x), Some(y)) => self.draw(&plot_area, x, y)?,
                _ => {
                    let style = TextStyle::from(("sans-serif", 14).into_font());
                    plot_area.draw_text("no data", &style, (W as i32 / 2 - 30, H as i32 / 2 - 40))?;
                }
            }
            root.present()?;
            Ok(())
        })();
        match drawn {
            Ok(()) => svg + "\n",
            Err(e) => format!("<svg xmlns=\"http://www.w3.org/2000/svg\"><text>{}: {e}</text></svg>\n", self.title),
        }
    }

    /// The y range: a log axis spans whole decades.
    fn y_range(&self, all: &[(f64, f64)]) -> Option<(f64, f64)> {
        if self.log_y {
            let (lo, hi) = all.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
            return lo.is_finite().then(|| {
                (10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)))
            });
        }
        span(all.iter().map(|p| p.1), 1e-9)
    }

    fn draw(
        &self,
        area: &DrawingArea<SVGBackend<'_>, Shift>,
        x: (f64, f64),
        y: (f64, f64),
    ) -> Result<(), Box<dyn std::error::Error>> {
        let (mut x, mut y) = (x, y);
        if self.equal_axes && !self.log_y {
            // Same units per pixel on both axes (a map must not distort).
            let (pw, ph) = (f64::from(W - LEGEND_W - 100), f64::from(H - 120));
            let scale = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
            let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
            x = (cx - scale * pw / 2.0, cx + scale * pw / 2.0);
            y = (cy - scale * ph / 2.0, cy + scale * ph / 2.0);
        }
        // The legend beside the chart, where it hides no data.
        let (area, legend) = area.split_horizontally(W - LEGEND_W);
        self.draw_legend(&legend)?;
        let mut builder = ChartBuilder::on(&area);
        builder.margin(10).x_label_area_size(40).y_label_area_size(80);
        if self.log_y {
            let mut chart = builder.build_cartesian_2d(x.0..x.1, (y.0..y.1).log_scale())?;
            chart.configure_mesh().x_desc(&self.x_label).y_desc(&self.y_label).draw()?;
            self.draw_series(&mut chart)
        } else {
            let mut chart = builder.build_cartesian_2d(x.0..x.1, y.0..y.1)?;
            chart.configure_mesh().x_desc(&self.x_label).y_desc(&self.y_label).draw()?;
            self.draw_series(&mut chart)
        }
    }

    fn draw_series<'a, X, Y>(
        &self,
        chart: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<X, Y>>,
    ) -> Result<(), Box<dyn std::error::Error>>
    where
        X: Ranged<ValueType = f64>,
        Y: Ranged<ValueType = f64>,
    {
        for s in &self.series {
            let c = rgb(s.color);
            let pts = self.drawable(s);
            let line = matches!(s.style, Style::Line | Style::LineMarkers);
            let markers = matches!(s.style, Style::Markers | Style::LineMarkers);
            if line {
                chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
            }
            if markers {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            }
        }
        Ok(())
    }

    /// One row per series: its colour and name.
    fn draw_legend(&self, area: &DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), Box<dyn std::error::Error>> {
        let text = TextStyle::from(("sans-serif", 12).into_font());
        for (i, s) in self.series.iter().enumerate() {
            let y = 30 + 20 * i as i32;
            let c = rgb(s.color);
            area.draw(&PathElement::new([(8, y), (28, y)], c.stroke_width(3)))?;
            area.draw_text(&s.name, &text, (34, y - 7))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_parse_and_nonsense_is_black() {
        assert_eq!(rgb("#1f77b4"), RGBColor(0x1f, 0x77, 0xb4));
        assert_eq!(rgb("#000"), RGBColor(0, 0, 0));
        assert_eq!(rgb("#fa0"), RGBColor(0xff, 0xaa, 0x00));
        assert_eq!(rgb("nonsense"), BLACK);
    }

    #[test]
    fn renders_series_and_survives_empty_input() {
        let mut p = Plot { title: "t".into(), log_y: true, ..Plot::default() };
        assert!(p.to_svg().contains("no data"));
        p.series.push(Series {
            name: "a<b".into(),
            color: "#d62728",
            style: Style::LineMarkers,
            // 0 cannot go on a log axis: left out, not an error.
            points: vec![(0.0, 1e-3), (1.0, 0.1), (2.0, 0.0)],
        });
        let svg = p.to_svg();
        assert!(svg.contains("<polyline") && svg.contains("<circle"), "{svg}");
        assert!(svg.contains("a&lt;b") && svg.trim_end().ends_with("</svg>"), "{svg}");
        assert!(!svg.contains("no data"));
    }
}
