//! Small dependency-free SVG line charts for the experiment reports: linear
//! or log-10 y axis, lines and/or markers, a legend. Viewable in any browser.

use std::fmt::Write;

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

/// "Nice" tick values covering [lo, hi].
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| span / s <= 7.0).unwrap_or(10.0 * mag);
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + step * 1e-9 {
        out.push(if v.abs() < step * 1e-9 { 0.0 } else { v });
        v += step;
    }
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

impl Plot {
    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = (900.0, 520.0);
        let (l, r, t, b) = (90.0, 200.0, 60.0, 60.0);
        let (pw, ph) = (w - l - r, h - t - b);
        let ty = |y: f64| if self.log_y { y.max(1e-300).log10() } else { y };
        let pts = self.series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
        let pts: Vec<(f64, f64)> = pts.filter(|p| !self.log_y || p.1 > 0.0).map(|&(x, y)| (x, ty(y))).collect();
        let mut svg = String::new();
        let _ = write!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = write!(svg, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
        let _ = write!(
            svg,
            r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#,
            l + pw / 2.0,
            esc(&self.title)
        );
        let _ = write!(
            svg,
            r##"<text x="{}" y="40" fill="#555" text-anchor="middle">{}</text>"##,
            l + pw / 2.0,
            esc(&self.subtitle)
        );
        if pts.is_empty() {
            let _ = write!(
                svg,
                r#"<text x="{}" y="{}" text-anchor="middle">no data</text></svg>"#,
                l + pw / 2.0,
                t + ph / 2.0
            );
            return svg;
        }
        let (mut x0, mut x1) = pts.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let (mut y0, mut y1) = pts.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
        if self.log_y {
            (y0, y1) = (y0.floor(), y1.ceil().max(y0.floor() + 1.0));
        } else {
            let pad = ((y1 - y0) * 0.05).max(1e-12);
            (y0, y1) = (y0 - pad, y1 + pad);
        }
        if x1 <= x0 {
            (x0, x1) = (x0 - 1.0, x1 + 1.0);
        }
        if self.equal_axes {
            let (sx, sy) = ((x1 - x0) / pw, (y1 - y0) / ph);
            let s = sx.max(sy);
            let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            (x0, x1, y0, y1) = (cx - s * pw / 2.0, cx + s * pw / 2.0, cy - s * ph / 2.0, cy + s * ph / 2.0);
        }
        let px = |x: f64| l + (x - x0) / (x1 - x0) * pw;
        let py = |y: f64| t + ph - (y - y0) / (y1 - y0) * ph;
        let _ = write!(svg, r##"<rect x="{l}" y="{t}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>"##);
        for xv in ticks(x0, x1) {
            let x = px(xv);
            let _ = write!(svg, r##"<line x1="{x:.1}" y1="{t}" x2="{x:.1}" y2="{}" stroke="#eee"/>"##, t + ph);
            let _ =
                write!(svg, r#"<text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"#, t + ph + 16.0, fmt_tick(xv));
        }
        let yt: Vec<f64> = if self.log_y { (y0 as i32..=y1 as i32).map(f64::from).collect() } else { ticks(y0, y1) };
        for yv in yt {
            let y = py(yv);
            let label = if self.log_y { format!("1e{}", yv as i32) } else { fmt_tick(yv) };
            let _ = write!(svg, r##"<line x1="{l}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#eee"/>"##, l + pw);
            let _ = write!(svg, r#"<text x="{}" y="{:.1}" text-anchor="end">{label}</text>"#, l - 6.0, y + 4.0);
        }
        let _ = write!(
            svg,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            l + pw / 2.0,
            h - 18.0,
            esc(&self.x_label)
        );
        let _ = write!(
            svg,
            r#"<text x="20" y="{}" text-anchor="middle" transform="rotate(-90 20 {})">{}</text>"#,
            t + ph / 2.0,
            t + ph / 2.0,
            esc(&self.y_label)
        );
        for (k, s) in self.series.iter().enumerate() {
            let p: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite() && (!self.log_y || p.1 > 0.0))
                .map(|&(x, y)| (px(x), py(ty(y))))
                .collect();
            if matches!(s.style, Style::Line | Style::LineMarkers) && p.len() > 1 {
                let d: Vec<String> = p.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = write!(
                    svg,
                    r#"<polyline fill="none" stroke="{}" stroke-width="1.3" points="{}"/>"#,
                    s.color,
                    d.join(" ")
                );
            }
            if matches!(s.style, Style::Markers | Style::LineMarkers) {
                for (x, y) in &p {
                    let _ = write!(svg, r#"<circle cx="{x:.1}" cy="{y:.1}" r="2.2" fill="{}"/>"#, s.color);
                }
            }
            let ly = t + 14.0 + 18.0 * k as f64;
            let _ = write!(
                svg,
                r#"<rect x="{}" y="{}" width="14" height="4" fill="{}"/>"#,
                l + pw + 12.0,
                ly - 4.0,
                s.color
            );
            let _ = write!(svg, r#"<text x="{}" y="{ly}">{}</text>"#, l + pw + 32.0, esc(&s.name));
        }
        svg.push_str("</svg>\n");
        svg
    }
}

fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) { format!("{v:.0e}") } else { format!("{}", (v * 1e6).round() / 1e6) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(0.013, 0.2);
        assert!(t.first().is_some_and(|v| *v >= 0.013) && t.len() >= 3);
    }

    #[test]
    fn renders_series_and_survives_empty_input() {
        let mut p = Plot { title: "t".into(), log_y: true, ..Plot::default() };
        assert!(p.to_svg().contains("no data"));
        p.series.push(Series {
            name: "a<b".into(),
            color: "red",
            style: Style::LineMarkers,
            points: vec![(0.0, 1e-3), (1.0, 0.1), (2.0, 0.0)],
        });
        let svg = p.to_svg();
        assert!(svg.contains("polyline") && svg.contains("a&lt;b") && svg.ends_with("</svg>\n"));
    }
}
