//! HTML reports, one self-contained file each (inline SVG plots by the
//! `plotters` crate, images as data URIs): per run from its telemetry and
//! summary; per suite from its records and metrics. Viewable offline.

use crate::campaign::{CampaignMetrics, Histogram, Proportion, RunRecord};
use crate::summary::Summary;
use crate::telemetry::LogContents;
use plotters::prelude::*;
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::Path;

const W: u32 = 640;
const H: u32 = 360;
const INTRUDER_COLOURS: [RGBColor; 4] = [RED, RGBColor(230, 120, 0), MAGENTA, RGBColor(0, 150, 0)];

#[derive(Deserialize)]
struct OwnPoint {
    t_s: f64,
    pos_ned_m: [f64; 3],
}

#[derive(Deserialize)]
struct IntruderPoint {
    pos_ned_m: [f64; 3],
}

#[derive(Deserialize)]
struct Intruders {
    intruders: Vec<IntruderPoint>,
}

#[derive(Deserialize)]
struct SepSample {
    horizontal_m: f64,
    vertical_m: f64,
}

#[derive(Deserialize)]
struct Seps {
    intruders: Vec<SepSample>,
}

#[derive(Deserialize)]
struct Estimate {
    id: u32,
    position_ned_m: [f64; 3],
    range_sigma_m: f64,
}

#[derive(Deserialize)]
struct Estimates {
    estimates: Vec<Estimate>,
}

#[derive(Deserialize)]
struct VisionFrame {
    tracks: Vec<VisionTrack>,
    #[serde(default)]
    detections: Vec<serde::de::IgnoredAny>,
}

#[derive(Deserialize)]
struct VisionTrack {
    confirmed: bool,
}

type Series = Vec<(f64, f64)>;

/// Index of a per-FDM-step topic in the decimation counters.
fn topic_slot(topic: &str) -> usize {
    match topic {
        "/own/truth" => 0,
        "/intruders/truth" => 1,
        _ => 2,
    }
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    let mut b = ((f64::INFINITY, f64::NEG_INFINITY), (f64::INFINITY, f64::NEG_INFINITY));
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        b.0 = (b.0.0.min(x), b.0.1.max(x));
        b.1 = (b.1.0.min(y), b.1.1.max(y));
    }
    (b.0.0.is_finite() && b.1.0.is_finite()).then_some(b)
}

/// Pads a range by 5 % (and to a minimum width).
fn padded((lo, hi): (f64, f64), min_width: f64) -> std::ops::Range<f64> {
    let w = (hi - lo).max(min_width);
    let mid = 0.5 * (lo + hi);
    (mid - 0.55 * w)..(mid + 0.55 * w)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// One SVG figure on a white ground; a drawing error becomes a line of text.
fn figure(title: &str, draw: impl FnOnce(&Area<'_>) -> Result<(), Box<dyn std::error::Error>>) -> String {
    let mut svg = String::new();
    let drawn = (|| -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    })();
    match drawn {
        Ok(()) => svg,
        Err(e) => format!("<p>{title}: {e}</p>"),
    }
}

/// A horizontal threshold line: its label, value and colour; the NMAC line
/// dark and dashed, the well-clear line teal and dotted (neither an intruder's
/// colour), so they tell apart in grey print too.
struct Threshold {
    label: String,
    value: f64,
    colour: RGBColor,
    dash_px: (u32, u32),
}

impl Threshold {
    fn nmac(value_m: f64, ft: u32) -> Self {
        Self {
            label: format!("NMAC {value_m:.0} m ({ft} ft)"),
            value: value_m,
            colour: RGBColor(180, 0, 0),
            dash_px: (8, 4),
        }
    }
    fn well_clear(value_m: f64, ft: u32) -> Self {
        Self {
            label: format!("well clear {value_m:.0} m ({ft} ft)"),
            value: value_m,
            colour: RGBColor(0, 140, 150),
            dash_px: (2, 3),
        }
    }
}

/// A point marked on a chart (start, end, closest approach, avoidance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mark {
    Start,
    End,
    Closest,
    Avoid,
}

/// A line chart: named series, threshold lines and marked points → SVG.
fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, RGBColor, Series)],
    refs: &[Threshold],
    equal_aspect: bool,
) -> String {
    marked_chart(title, x_label, y_label, series, refs, &[], equal_aspect)
}

fn marked_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, RGBColor, Series)],
    refs: &[Threshold],
    marks: &[(Mark, RGBColor, (f64, f64))],
    equal_aspect: bool,
) -> String {
    let Some((xr, yr)) = bounds(series.iter().flat_map(|s| s.2.iter().copied())) else {
        return format!("<p>{title}: no data</p>");
    };
    let yr = refs.iter().fold(yr, |(lo, hi), r| (lo.min(r.value), hi.max(r.value)));
    let (mut xr, mut yr) = (padded(xr, 1.0), padded(yr, 1.0));
    if equal_aspect {
        // Same metres per pixel on both axes (a top view must not distort the geometry).
        let plot_w = f64::from(W - 80);
        let plot_h = f64::from(H - 70);
        let scale = ((xr.end - xr.start) / plot_w).max((yr.end - yr.start) / plot_h);
        let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
        xr = (cx - scale * plot_w / 2.0)..(cx + scale * plot_w / 2.0);
        yr = (cy - scale * plot_h / 2.0)..(cy + scale * plot_h / 2.0);
    }
    figure(title, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(xr.clone(), yr.clone())?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).light_line_style(WHITE.mix(0.0)).draw()?;
        for r in refs {
            let c = r.colour;
            let (on, off) = r.dash_px;
            chart
                .draw_series(DashedLineSeries::new(
                    [(xr.start, r.value), (xr.end, r.value)],
                    on,
                    off,
                    c.stroke_width(2),
                ))?
                .label(r.label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
        }
        // In reverse: the first series (the own aircraft) ends on top.
        for (name, colour, pts) in series.iter().rev() {
            let c = *colour;
            let drawn = chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
            if !name.is_empty() {
                drawn
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
            }
        }
        draw_marks(&mut chart, marks)?;
        chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK.mix(0.3)).draw()?;
        Ok(())
    })
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The marked points (their key is under the chart: [`MARK_KEY`]).
fn draw_marks(
    chart: &mut Chart<'_, '_>,
    marks: &[(Mark, RGBColor, (f64, f64))],
) -> Result<(), Box<dyn std::error::Error>> {
    for &(mark, colour, at) in marks {
        let style = colour.stroke_width(2);
        match mark {
            Mark::Start => chart.draw_series(std::iter::once(Circle::new(at, 5, style)))?,
            Mark::End => chart.draw_series(std::iter::once(Circle::new(at, 4, colour.filled())))?,
            Mark::Closest => chart.draw_series(std::iter::once(Cross::new(at, 6, style)))?,
            Mark::Avoid => chart.draw_series(std::iter::once(TriangleMarker::new(at, 7, colour.filled())))?,
        };
    }
    Ok(())
}

/// What the marks of the top view mean, in the tracks' colours.
const MARK_KEY: &str =
    "○ start &nbsp; ● end &nbsp; × positions at the closest approach &nbsp; ▲ where the avoidance began";

/// A histogram (counts per fixed bin) → SVG.
fn histogram_chart(title: &str, x_label: &str, h: &Histogram) -> String {
    let (Some(first), Some(last)) = (h.bins.first(), h.bins.last()) else {
        return format!("<p>{title}: no data</p>");
    };
    let x = first.0..(last.0 + h.bin_width);
    let top = h.bins.iter().map(|b| b.1).max().unwrap_or(1) as f64 * 1.1;
    figure(title, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(x, 0.0..top)?;
        // Whole runs only: as many labels as counts (up to 10), no fractions.
        let labels = (top as usize).clamp(2, 10);
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("runs")
            .y_labels(labels)
            .y_label_formatter(&|v| if v.fract().abs() < 1e-9 { format!("{v:.0}") } else { String::new() })
            .draw()?;
        chart.draw_series(h.bins.iter().map(|&(start, n)| {
            Rectangle::new([(start, 0.0), (start + h.bin_width * 0.95, n as f64)], BLUE.mix(0.6).filled())
        }))?;
        Ok(())
    })
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn opt(v: Option<f64>, unit: &str, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$} {unit}"))
}

const STYLE: &str = "<style>body{font-family:sans-serif;max-width:1320px;margin:1em auto;color:#222}\
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}\
.fail{color:#b00;font-weight:bold}.pass{color:#070}.grid{display:flex;flex-wrap:wrap;gap:8px}\
figure{margin:0}figcaption{font-size:90%}</style>";

/// The per-run report: what happened, from the run's telemetry and summary.
pub fn run_report(summary: &Summary, log: &LogContents, frames_dir: Option<&Path>) -> String {
    let mut own: Vec<OwnPoint> = Vec::new();
    let mut intr: Vec<(f64, Vec<[f64; 3]>)> = Vec::new();
    let mut seps: Vec<(f64, Vec<(f64, f64)>)> = Vec::new();
    let mut est: Vec<(f64, Vec<Estimate>)> = Vec::new();
    let mut confirmed: Series = Vec::new();
    // Detections summed over the cameras of one capture (they share its time).
    let mut detections: Series = Vec::new();
    // The per-FDM-step topics are plotted at ~10 Hz: only every 12th message
    // of each is decoded (most of a log is these, at 120 Hz).
    let every = 12;
    let mut seen = [0usize; 3];
    let mut keep = |k: usize| {
        seen[k] += 1;
        (seen[k] - 1).is_multiple_of(every)
    };
    for m in &log.messages {
        let t = ns_to_s(m.log_time_ns);
        match m.topic.as_str() {
            "/own/truth" | "/intruders/truth" | "/separation" if !keep(topic_slot(&m.topic)) => {}
            "/own/truth" => {
                if let Ok(p) = serde_json::from_slice::<OwnPoint>(&m.data) {
                    own.push(p);
                }
            }
            "/intruders/truth" => {
                if let Ok(p) = serde_json::from_slice::<Intruders>(&m.data) {
                    intr.push((t, p.intruders.into_iter().map(|i| i.pos_ned_m).collect()));
                }
            }
            "/separation" => {
                if let Ok(p) = serde_json::from_slice::<Seps>(&m.data) {
                    seps.push((t, p.intruders.into_iter().map(|s| (s.horizontal_m, s.vertical_m)).collect()));
                }
            }
            "/saa/estimates" => {
                if let Ok(p) = serde_json::from_slice::<Estimates>(&m.data) {
                    est.push((t, p.estimates));
                }
            }
            topic if topic.starts_with("/vision/") => {
                if let Ok(f) = serde_json::from_slice::<VisionFrame>(&m.data) {
                    let n = f.tracks.iter().filter(|t| t.confirmed).count() as f64;
                    let d = f.detections.len() as f64;
                    match (confirmed.last_mut(), detections.last_mut()) {
                        (Some(c), Some(dd)) if c.0 == t => {
                            c.1 += n;
                            dd.1 += d;
                        }
                        _ => {
                            confirmed.push((t, n));
                            detections.push((t, d));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    let names: Vec<&str> = summary.intruders.iter().map(|s| s.intruder.as_str()).collect();
    let n_intr = names.len();
    let own_top: Series = own.iter().map(|p| (p.pos_ned_m[1], p.pos_ned_m[0])).collect();
    let own_alt: Series = own.iter().map(|p| (p.t_s, -p.pos_ned_m[2])).collect();
    let mut top = vec![("own".to_owned(), BLUE, own_top)];
    let mut side = vec![("own".to_owned(), BLUE, own_alt)];
    let mut horiz = Vec::new();
    let mut vert = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let c = INTRUDER_COLOURS[k % INTRUDER_COLOURS.len()];
        let pts = intr.iter().filter_map(|(t, v)| v.get(k).map(|p| (*t, *p)));
        let (tp, sp): (Series, Series) = pts.map(|(t, p)| ((p[1], p[0]), (t, -p[2]))).unzip();
        top.push((name.to_string(), c, tp));
        side.push((name.to_string(), c, sp));
        let s = seps.iter().filter_map(|(t, v)| v.get(k).map(|s| (*t, *s)));
        let (h, v): (Series, Series) = s.map(|(t, (h, v))| ((t, h), (t, v))).unzip();
        horiz.push((format!("{name} horizontal"), c, h));
        vert.push((format!("{name} vertical"), c, v));
    }
    // Estimated range (and its ±σ) against the true range, per filter.
    let true_range = |t: f64, k: usize| -> Option<f64> {
        let (ip, op) = (intruder_at(&intr, t, k)?, own_at(&own, t)?);
        let d = [ip[0] - op.pos_ned_m[0], ip[1] - op.pos_ned_m[1], ip[2] - op.pos_ned_m[2]];
        Some((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
    };
    let mut by_filter: std::collections::BTreeMap<u32, (Series, Series, Series)> = Default::default();
    for (t, es) in &est {
        for e in es {
            let r = e.position_ned_m.iter().map(|v| v * v).sum::<f64>().sqrt();
            let f = by_filter.entry(e.id).or_default();
            f.0.push((*t, r));
            f.1.push((*t, r + e.range_sigma_m));
            f.2.push((*t, (r - e.range_sigma_m).max(0.0)));
        }
    }
    let mut range_series = Vec::new();
    for k in 0..n_intr {
        let c = INTRUDER_COLOURS[k % INTRUDER_COLOURS.len()];
        let t0 = est.iter().find(|e| !e.1.is_empty()).map_or(0.0, |e| e.0 - 5.0);
        let truth: Series =
            intr.iter().filter(|(t, _)| *t >= t0).filter_map(|(t, _)| Some((*t, true_range(*t, k)?))).collect();
        range_series.push((format!("{} true", names[k]), c, truth));
    }
    for (id, (r, hi, lo)) in by_filter {
        range_series.push((format!("filter {id}"), BLACK, r));
        range_series.push((format!("filter {id} ±σ"), RGBColor(150, 150, 150), hi));
        range_series.push((String::new(), RGBColor(150, 150, 150), lo));
    }
    let crit_h = [Threshold::nmac(152.4, 500), Threshold::well_clear(609.6, 2000)];
    let crit_v = [Threshold::nmac(30.48, 100), Threshold::well_clear(76.2, 250)];
    let marks = top_view_marks(summary, &own, &intr);

    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{} — saa-sim run</title>{STYLE}</head><body>",
        esc(&summary.scenario)
    );
    let verdict = if summary.pass.passed { "<span class=pass>PASS</span>" } else { "<span class=fail>FAIL</span>" };
    let _ = write!(h, "<h1>{} {verdict}</h1>", esc(&summary.scenario));
    let fidelity = summary.vision.as_ref().map_or("vision off".into(), |v| v.fidelity.to_string());
    let saa = summary.saa.as_ref();
    let rows = [
        ("seed", summary.seed.to_string()),
        ("fidelity", fidelity.clone()),
        (
            "simulated",
            format!(
                "{:.1} s in {:.1} s wall ({:.1}× real time)",
                summary.simulated_s, summary.wall_s, summary.real_time_factor
            ),
        ),
        ("closest approach", closest_approach(summary)),
        ("NMAC / well clear lost", format!("{} / {}", summary.nmac, summary.well_clear_lost)),
        (
            "first confirmed track",
            format!("{} at {}", opt(summary.first_detection_t_s, "s", 1), opt(summary.first_detection_range_m, "m", 0)),
        ),
        (
            "avoidance",
            match saa {
                Some(s) if s.decision.avoidance_enabled => format!(
                    "on; decision {} ({} after the first track)",
                    opt(s.decision.first_avoid_t_s, "s", 1),
                    opt(s.detection_to_decision_s, "s", 1)
                ),
                Some(_) => "off (estimated and assessed only)".into(),
                None => "—".into(),
            },
        ),
        (
            "failures",
            if summary.pass.failures.is_empty() { "none".into() } else { esc(&summary.pass.failures.join("; ")) },
        ),
        ("telemetry sha256", summary.telemetry_sha256.clone()),
    ];
    let mut rows = rows.to_vec();
    if let Some(l) = &summary.launch {
        let launch = format!(
            "armed {}, catapult fired {}, released {} at {}, encounter started {}",
            opt(l.armed_t_s, "s", 2),
            opt(l.fired_t_s, "s", 2),
            opt(l.released_t_s, "s", 2),
            opt(l.release_speed_mps, "m/s", 1),
            opt(l.encounter_start_t_s, "s", 2)
        );
        rows.insert(rows.len() - 2, ("launch", launch));
    }
    if let Some(p) = &summary.px4 {
        let px4 = format!(
            "modes {}; {} repositions, {} for the avoidance; course at the avoidance {}, commanded {}, flown change {}",
            esc(&p.modes_seen.join(" → ")),
            p.repositions_sent,
            p.avoidance_repositions,
            opt(p.course_at_avoidance_deg, "°", 0),
            opt(p.commanded_course_deg, "°", 0),
            opt(p.flown_course_change_deg, "°", 0)
        );
        rows.insert(rows.len() - 2, ("PX4", px4));
    }
    if let Some(g) = &summary.ground_impact {
        let impact = format!(
            "at {}, {:.1} m/s, descending {:.1} m/s",
            opt(Some(g.t_s), "s", 2),
            g.ground_speed_mps,
            g.descent_rate_mps
        );
        rows.insert(rows.len() - 2, ("ground impact", impact));
    }
    h.push_str("<table>");
    for (k, v) in rows {
        let _ = write!(h, "<tr><th>{k}</th><td>{v}</td></tr>");
    }
    h.push_str("</table>");
    if let Some(s) = saa {
        for r in &s.decision.ranging {
            let _ = write!(h, "<p>ranging {}</p>", esc(&r.describe()));
        }
        for m in &s.decision.manoeuvres {
            let _ = write!(h, "<p>manoeuvre {}</p>", esc(&m.describe()));
        }
    }
    h.push_str("<div class=grid>");
    let _ = write!(
        h,
        "<figure>{}<figcaption>{MARK_KEY}</figcaption></figure>",
        marked_chart("Top view", "east, m", "north, m", &top, &[], &marks, true)
    );
    h.push_str(&line_chart("Side view", "t, s", "altitude above the origin, m", &side, &[], false));
    h.push_str(&line_chart("Horizontal separation", "t, s", "m", &horiz, &crit_h, false));
    h.push_str(&line_chart("Vertical separation", "t, s", "m", &vert, &crit_v, false));
    if est.iter().any(|e| !e.1.is_empty()) {
        let _ = write!(
            h,
            "<figure>{}<figcaption>{}</figcaption></figure>",
            line_chart("Range: estimate ±σ and truth", "t, s", "m", &range_series, &[], false),
            consistency_note(summary)
        );
    }
    if !detections.is_empty() {
        let s = vec![
            ("detections (all cameras)".to_owned(), RGBColor(120, 120, 120), detections),
            ("confirmed tracks".to_owned(), BLUE, confirmed),
        ];
        let _ = write!(
            h,
            "<figure>{}<figcaption>Per capture: what the detector segmented (candidates: in clutter \
             most are never confirmed) and the tracks the tracker confirmed.</figcaption></figure>",
            line_chart("Detection", "t, s", "per capture", &s, &[], false)
        );
    }
    h.push_str("</div>");
    match frames_dir.filter(|d| d.is_dir()) {
        Some(d) => {
            h.push_str("<h2>Frames around the first confirmed detection</h2><div class=grid>");
            let mut files: Vec<_> = std::fs::read_dir(d)
                .into_iter()
                .flatten()
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "png"))
                .collect();
            files.sort();
            for f in files {
                if let Ok(bytes) = std::fs::read(&f) {
                    use base64::Engine;
                    let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
                    let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                    let _ = write!(
                        h,
                        "<figure><img src=\"data:image/png;base64,{b64}\" width=\"376\"><figcaption>{}</figcaption></figure>",
                        crop_caption(&f, &name)
                    );
                }
            }
            h.push_str("</div>");
        }
        None if fidelity == "measurement" => {
            h.push_str("<p>Measurement fidelity: no camera frames were rendered in this run.</p>");
        }
        None => {}
    }
    h.push_str("</body></html>\n");
    h
}

/// A crop's caption from its `.json` (camera, time, range, size), else its file name.
fn crop_caption(png: &Path, name: &str) -> String {
    let text = std::fs::read_to_string(png.with_file_name(format!("{name}.json")));
    let Some(c) = text.ok().and_then(|t| serde_json::from_str::<crate::vision::CropCaption>(&t).ok()) else {
        return esc(name);
    };
    let nearest = c.nearest.map_or(String::new(), |(n, r)| format!(", {} at {r:.0} m", esc(&n)));
    let [w, hh] = c.track_size_px;
    format!(
        "{}: {}, t = {:.2} s{nearest}, track {w:.0}×{hh:.0} px",
        esc(&name.splitn(3, '-').nth(2).unwrap_or(name).trim_end_matches(".png").replace('-', " ")),
        esc(&c.camera),
        c.t_s
    )
}

/// The own truth sample at (or first after) `t`.
fn own_at(own: &[OwnPoint], t: f64) -> Option<&OwnPoint> {
    own.get(own.partition_point(|p| p.t_s < t - 1e-9))
}

/// Intruder `k`'s position at (or first after) `t`.
fn intruder_at(intr: &[(f64, Vec<[f64; 3]>)], t: f64, k: usize) -> Option<&[f64; 3]> {
    intr.get(intr.partition_point(|(ti, _)| *ti < t - 1e-9))?.1.get(k)
}

/// Start and end of every track, each aircraft where the closest approach
/// to each intruder happened, and the own aircraft where avoidance began.
fn top_view_marks(
    summary: &Summary,
    own: &[OwnPoint],
    intr: &[(f64, Vec<[f64; 3]>)],
) -> Vec<(Mark, RGBColor, (f64, f64))> {
    let en = |p: &[f64; 3]| (p[1], p[0]);
    let own_en = |t: f64| own_at(own, t).map(|p| en(&p.pos_ned_m));
    let intr_en = |t: f64, k: usize| intruder_at(intr, t, k).map(en);
    let mut marks = Vec::new();
    if let (Some(a), Some(b)) = (own.first(), own.last()) {
        marks.push((Mark::Start, BLUE, en(&a.pos_ned_m)));
        marks.push((Mark::End, BLUE, en(&b.pos_ned_m)));
    }
    for (k, sep) in summary.intruders.iter().enumerate() {
        let c = INTRUDER_COLOURS[k % INTRUDER_COLOURS.len()];
        let track: Vec<(f64, f64)> = intr.iter().filter_map(|(_, v)| v.get(k).map(en)).collect();
        if let (Some(a), Some(b)) = (track.first(), track.last()) {
            marks.push((Mark::Start, c, *a));
            marks.push((Mark::End, c, *b));
        }
        let t = sep.min_3d.t_s;
        if t.is_finite() {
            marks.extend(own_en(t).map(|p| (Mark::Closest, BLUE, p)));
            marks.extend(intr_en(t, k).map(|p| (Mark::Closest, c, p)));
        }
    }
    if let Some(t) = summary.saa.as_ref().and_then(|s| s.decision.first_avoid_t_s) {
        marks.extend(own_en(t).map(|p| (Mark::Avoid, BLUE, p)));
    }
    marks
}

/// The closest approach in one line: 3-D, horizontal, and the height apart there.
fn closest_approach(summary: &Summary) -> String {
    format!(
        "3-D {} at {}; horizontal {}{}",
        opt(summary.min_separation_3d_m, "m", 0),
        opt(summary.min_separation_3d_t_s, "s", 1),
        opt(summary.min_separation_horizontal_m, "m", 0),
        summary
            .vertical_at_least_horizontal_m()
            .map_or(String::new(), |v| format!(", {v:.0} m apart vertically there"))
    )
}

/// What ±σ means and whether the filters kept to it (NEES against its expectation).
fn consistency_note(summary: &Summary) -> String {
    let mut note = "±σ is each filter's own 1-σ range uncertainty: a truth often outside it means an \
                    overconfident filter."
        .to_owned();
    for i in summary.saa.iter().flat_map(|s| s.intruders.iter()) {
        if let Some(n) = i.nees_mean {
            let _ = write!(
                note,
                " {}: mean NEES {n:.1} over its 7 states (a consistent filter averages ≈ 7).",
                esc(&i.name)
            );
        }
    }
    note
}

fn fmt_prop(p: &Proportion) -> String {
    match (p.p, p.ci95) {
        (Some(v), Some([lo, hi])) => format!("{}/{} = {v:.3} [{lo:.3}, {hi:.3}]", p.count, p.n),
        _ => "—".into(),
    }
}

/// The suite's index: metrics with intervals, histograms, every run with a link to its report.
pub fn suite_report(name: &str, description: &str, m: &CampaignMetrics, records: &[RunRecord]) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{} — saa-sim suite</title>{STYLE}</head><body>",
        esc(name)
    );
    let _ = write!(h, "<h1>Suite {}</h1><p>{}</p>", esc(name), esc(description));
    let _ = write!(
        h,
        "<p>{} runs: {} passed, {} failed, {} errors.</p><table><tr><th></th><th>equipped</th><th>unequipped</th></tr>",
        m.runs, m.passed, m.failed, m.errors
    );
    let rows: [(&str, String, String); 5] = [
        ("runs", m.equipped.runs.to_string(), m.unequipped.runs.to_string()),
        ("P(NMAC) [95 %]", fmt_prop(&m.equipped.nmac), fmt_prop(&m.unequipped.nmac)),
        ("P(well-clear loss)", fmt_prop(&m.equipped.well_clear_loss), fmt_prop(&m.unequipped.well_clear_loss)),
        ("alert rate", fmt_prop(&m.equipped.alert), fmt_prop(&m.unequipped.alert)),
        (
            "detection range median (p10…p90)",
            sample(&m.equipped.detection_range_m),
            sample(&m.unequipped.detection_range_m),
        ),
    ];
    for (k, a, b) in rows {
        let _ = write!(h, "<tr><th>{k}</th><td>{a}</td><td>{b}</td></tr>");
    }
    h.push_str("</table>");
    if m.paired_encounters > 0 {
        let rr = &m.risk_ratio;
        let _ = write!(
            h,
            "<p><b>Risk ratio</b> P(NMAC | equipped) / P(NMAC | unequipped) = {} {} over {} paired encounters \
             ({} NMACs resolved, {} unresolved, {} induced; {}).</p>",
            rr.ratio.map_or("—".into(), |r| format!("{r:.3}")),
            rr.ci95.map_or(String::new(), |[a, b]| format!("[{a:.3}, {b:.3}] 95 %")),
            m.paired_encounters,
            m.nmac_resolved,
            m.nmac_unresolved,
            m.nmac_induced,
            esc(&rr.method)
        );
    }
    if let Some(w) = &m.weighted {
        weighted_table(&mut h, w);
    }
    if let Some(a) = &m.agreement {
        let _ = write!(
            h,
            "<h2>Measurement vs rendered fidelity</h2><p>{} encounters run both ways: NMAC agrees in {}, well-clear \
             loss in {}, alert in {}; first-detection range (measurement − rendered)/rendered median {}, minimum \
             separation difference median {}.</p><table><tr><th>encounter</th><th>detection range, m (rendered / \
             measurement)</th><th>min separation, m</th><th>NMAC</th><th>well clear lost</th></tr>",
            a.pairs,
            a.nmac_agree,
            a.well_clear_agree,
            a.alert_agree,
            a.detection_range_rel_diff.median.map_or("—".into(), |v| format!("{:+.0} %", v * 100.0)),
            a.min_separation_diff_m.median.map_or("—".into(), |v| format!("{v:+.0} m"))
        );
        let o = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:.0}"));
        for r in &a.rows {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{} / {}</td><td>{} / {}</td><td>{} / {}</td><td>{} / {}</td></tr>",
                esc(&r.group),
                o(r.detection_range_m[0]),
                o(r.detection_range_m[1]),
                o(r.min_separation_3d_m[0]),
                o(r.min_separation_3d_m[1]),
                r.nmac[0],
                r.nmac[1],
                r.well_clear_lost[0],
                r.well_clear_lost[1]
            );
        }
        h.push_str("</table>");
    }
    h.push_str("<div class=grid>");
    h.push_str(&histogram_chart("First-detection range", "m", &m.detection_range_histogram_m));
    h.push_str(&histogram_chart("Minimum 3-D separation", "m", &m.min_separation_histogram_m));
    h.push_str(
        "</div><h2>Runs</h2><p>Click a column's heading to sort by it. NMACs and well-clear losses are flagged.</p>\
         <table id=runs><tr><th>#</th><th>run</th><th>verdict</th><th>NMAC</th><th>well clear lost</th>\
         <th>min 3-D, m</th><th>detection range, m</th><th>failures</th></tr>",
    );
    for r in records {
        let verdict = if r.passed { "<span class=pass>pass</span>" } else { "<span class=fail>FAIL</span>" };
        let flag = |lost: bool| if lost { "<span class=fail>yes</span>" } else { "no" };
        let _ = write!(
            h,
            "<tr><td>{}</td><td><a href=\"runs/{}/report.html\">{}</a></td><td>{verdict}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            r.index,
            esc(&r.id),
            esc(&r.id),
            flag(r.nmac),
            flag(r.well_clear_lost),
            r.min_separation_3d_m.map_or("—".into(), |v| format!("{v:.0}")),
            r.first_detection_range_m.map_or("—".into(), |v| format!("{v:.0}")),
            esc(&r.failures.join("; "))
        );
    }
    h.push_str("</table>");
    h.push_str(SORT_SCRIPT);
    h.push_str("</body></html>\n");
    h
}

/// Sorts the runs table by a clicked heading (numbers as numbers; again: reversed).
const SORT_SCRIPT: &str = "<script>document.querySelectorAll('#runs th').forEach((th, col) => {\
th.style.cursor = 'pointer'; th.onclick = () => { const t = document.getElementById('runs');\
const rows = [...t.rows].slice(1); const key = r => { const v = r.cells[col].innerText;\
const n = parseFloat(v); return isNaN(n) ? v : n; }; const dir = th.dataset.dir === 'up' ? -1 : 1;\
th.dataset.dir = dir === 1 ? 'up' : 'down'; rows.sort((a, b) => { const x = key(a), y = key(b);\
return (x < y ? -1 : x > y ? 1 : 0) * dir; }); rows.forEach(r => r.parentNode.appendChild(r)); }; });</script>";

fn sample(s: &crate::campaign::Sample) -> String {
    match (s.median, s.p10, s.p90) {
        (Some(m), Some(a), Some(b)) => format!("{m:.0} ({a:.0}…{b:.0}), n = {}", s.n),
        _ => "—".into(),
    }
}

/// The importance-weighted estimates (encounter-model sets): the rates of the
/// nominal airspace, per event and well-clear definition.
fn weighted_table(h: &mut String, w: &crate::campaign::Weighted) {
    let num = |x: f64| if x == 0.0 { "0".to_owned() } else { format!("{x:.2e}") };
    let rate = |r: &crate::campaign::WeightedRate| {
        format!("{} <small>[{}, {}] · {} enc.</small>", num(r.p), num(r.ci95[0]), num(r.ci95[1]), r.count)
    };
    let ratio = |r: &crate::campaign::WeightedRatio| {
        let ci = r.ci95.map_or(String::new(), |[a, b]| format!(" <small>[{a:.2}, {b:.2}]</small>"));
        format!("{}{ci}", r.ratio.map_or("—".into(), |v| format!("{v:.2}")))
    };
    let _ = write!(
        h,
        "<h2>Weighted: the nominal airspace</h2><p>{} encounters, importance weights worth {:.0} unweighted \
         ones; 95 % intervals from a paired bootstrap.</p><table><tr><th>event</th><th>equipped</th>\
         <th>unequipped</th><th>risk ratio</th><th>alert before the unequipped loss (median)</th>\
         <th>resolved / unresolved / induced</th></tr>",
        w.encounters, w.effective_encounters
    );
    let _ = write!(
        h,
        "<tr><th>NMAC</th><td>{}</td><td>{}</td><td>{}</td><td>—</td><td>—</td></tr>",
        rate(&w.nmac_equipped),
        rate(&w.nmac_unequipped),
        ratio(&w.risk_ratio_nmac)
    );
    for d in &w.well_clear {
        let lead = d.alert_lead_s.median.map_or("—".into(), |m| format!("{m:.1} s"));
        let _ = write!(
            h,
            "<tr><th>loss of well clear, {}</th><td>{}</td><td>{}</td><td>{}</td><td>{lead} \
             <small>(no alert in {})</small></td><td>{} / {} / {}</td></tr>",
            esc(&d.definition),
            rate(&d.equipped),
            rate(&d.unequipped),
            ratio(&d.risk_ratio),
            d.losses_without_alert,
            d.resolved,
            d.unresolved,
            d.induced
        );
    }
    h.push_str("</table>");
}

/// Writes `report.html` beside a run's summary, from its telemetry.
pub fn write_run_report(out_dir: &Path, summary: &Summary) -> crate::Result<()> {
    let log = crate::telemetry::read_log(&out_dir.join("telemetry.mcap"))?;
    let frames = out_dir.join("first-detection");
    let html = run_report(summary, &log, Some(&frames));
    let p = out_dir.join("report.html");
    std::fs::write(&p, html).map_err(|source| crate::SimError::Io { path: p, source })
}
