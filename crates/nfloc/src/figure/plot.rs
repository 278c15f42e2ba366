//! Pictures of the figures (PNG and SVG from the same drawing code): log axes where the paper's
//! are, the paper's scheme names in the legend, bounds dashed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use super::experiments::Plan;
use super::{Figure, Row, TableRow};
use crate::NflocError;

const SIZE: (u32, u32) = (1100, 760);

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans is embedded (no system font needed); registering twice cannot happen.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> NflocError {
    NflocError::Write { path: path.display().to_string(), source: std::io::Error::other(e.to_string()) }
}

/// Draws with `$draw(area)` into `stem.png` and `stem.svg` (the same drawing code on both
/// backends).
macro_rules! both {
    ($stem:expr, $draw:expr) => {{
        fonts();
        let stem: &Path = $stem;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        {
            let area = BitMapBackend::new(&png, SIZE).into_drawing_area();
            area.fill(&WHITE).map_err(|e| err(&png, e))?;
            $draw(&area).map_err(|e| err(&png, e))?;
            area.present().map_err(|e| err(&png, e))?;
        }
        {
            let area = SVGBackend::new(&svg, SIZE).into_drawing_area();
            area.fill(&WHITE).map_err(|e| err(&svg, e))?;
            $draw(&area).map_err(|e| err(&svg, e))?;
            area.present().map_err(|e| err(&svg, e))?;
        }
        Ok(())
    }};
}

/// The bound series: label, dash length, column.
type Column = fn(&TableRow) -> Option<f64>;
const BOUNDS: [(&str, u32, Column); 3] = [
    ("Conditional", 3, |r| r.peb_cond),
    ("KnownPilot", 8, |r| r.peb_known),
    ("paper-style", 14, |r| r.peb_paper),
];

/// A series: name, points, dashed, colour index.
struct Series {
    name: String,
    pts: Vec<(f64, f64)>,
    dashed: Option<u32>,
    colour: usize,
}

fn series_for(fig: Figure, plan: &Plan, t: &[TableRow]) -> Vec<Series> {
    let mut out = Vec::new();
    let names: Vec<String> = plan.schemes.iter().map(|s| s.name.clone()).collect();
    let pts = |scheme: &str, f: &dyn Fn(&TableRow) -> Option<f64>| -> Vec<(f64, f64)> {
        t.iter()
            .filter(|r| r.scheme == scheme)
            .filter_map(|r| f(r).filter(|v| v.is_finite() && *v > 0.0).map(|v| (r.x, v)))
            .collect()
    };
    let bound_letter = |s: &str| match s {
        "Optimal" => "O",
        "Random" => "R",
        "Phase-only" => "P",
        "Single-carrier" => "S",
        "Optimal 2" => "O2",
        "Phase-only 2" => "P2",
        _ => "",
    };
    match fig {
        Figure::CrbVsSnr => {
            for (c, s) in names.iter().enumerate() {
                let l = bound_letter(s);
                for (kind, dash, f) in BOUNDS {
                    out.push(Series {
                        name: format!("CRB-{l} {kind}"),
                        pts: pts(s, &f),
                        dashed: Some(dash),
                        colour: c,
                    });
                }
            }
        }
        Figure::RmseVsSnr => {
            for (c, s) in names.iter().enumerate() {
                out.push(Series { name: s.clone(), pts: pts(s, &|r| r.rmse), dashed: None, colour: c });
            }
            for (kind, dash, f) in BOUNDS {
                out.push(Series {
                    name: format!("CRB-O {kind}"),
                    pts: pts(&names[0], &f),
                    dashed: Some(dash),
                    colour: 0,
                });
            }
        }
        _ => {
            for (c, s) in names.iter().enumerate() {
                out.push(Series { name: s.clone(), pts: pts(s, &|r| r.rmse), dashed: None, colour: c });
                if fig != Figure::Convergence || matches!(s.as_str(), "Optimal" | "Random") {
                    for (kind, dash, f) in &BOUNDS[..2] {
                        out.push(Series {
                            name: format!("{s}: {kind} PEB"),
                            pts: pts(s, f),
                            dashed: Some(*dash),
                            colour: c,
                        });
                    }
                }
            }
        }
    }
    out.retain(|s| !s.pts.is_empty());
    out
}

fn title(fig: Figure) -> &'static str {
    match fig {
        Figure::CrbVsSnr => "Position error bounds vs SNR (user-averaged)",
        Figure::RmseVsSnr => "RMSE of Algorithm 1 vs SNR",
        Figure::RmseVsNt => "RMSE vs TTDs per RF chain (-5 dB)",
        Figure::RmseVsM => "RMSE vs number of subcarriers",
        Figure::Convergence => "RMSE per iteration of Algorithm 2 (-5 dB)",
        Figure::Track => "Estimates per step (-10 dB)",
        Figure::Heatmap => "KnownPilot PEB of one user, Q focused on (8 m, pi/4), -10 dB",
    }
}

fn draw_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: Figure,
    plan: &Plan,
    series: &[Series],
) -> Result<(), String> {
    let xs: Vec<f64> = series.iter().flat_map(|s| s.pts.iter().map(|p| p.0)).collect();
    let ys: Vec<f64> = series.iter().flat_map(|s| s.pts.iter().map(|p| p.1)).collect();
    let (x0, x1) = (
        xs.iter().copied().fold(f64::INFINITY, f64::min),
        xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (y0, y1) = (
        ys.iter().copied().fold(f64::INFINITY, f64::min),
        ys.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (x0, x1) = if x1 > x0 { (x0, x1) } else { (x0 - 1.0, x0 + 1.0) };
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    let e = |e: &dyn std::fmt::Debug| format!("{e:?}");
    let mut chart = ChartBuilder::on(area);
    chart.caption(title(fig), ("sans-serif", 26)).margin(16).x_label_area_size(50).y_label_area_size(90);
    macro_rules! body {
        ($c:expr) => {{
            let mut c = $c;
            c.configure_mesh()
                .x_desc(plan.x_label)
                .y_desc(plan.y_label)
                .label_style(("sans-serif", 18))
                .axis_desc_style(("sans-serif", 20))
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .x_label_formatter(&|v| format!("{v}"))
                .x_labels(12)
                .draw()
                .map_err(|x| e(&x))?;
            for s in series {
                let col = Palette99::pick(s.colour).to_rgba();
                let style = ShapeStyle { color: col, filled: false, stroke_width: 2 };
                match s.dashed {
                    None => {
                        c.draw_series(LineSeries::new(s.pts.clone(), style))
                            .map_err(|x| e(&x))?
                            .label(s.name.clone())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                        c.draw_series(s.pts.iter().map(|&p| Circle::new(p, 4, style.filled())))
                            .map_err(|x| e(&x))?;
                    }
                    Some(d) => {
                        c.draw_series(DashedLineSeries::new(s.pts.clone(), d, 5, style))
                            .map_err(|x| e(&x))?
                            .label(s.name.clone())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], style));
                    }
                }
            }
            c.configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|x| e(&x))?;
        }};
    }
    if plan.x_log {
        body!(chart.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|x| e(&x))?);
    } else {
        body!(chart.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(|x| e(&x))?);
    }
    Ok(())
}

/// Line figures (RMSE and bounds).
pub(crate) fn lines(stem: &Path, fig: Figure, plan: &Plan, t: &[TableRow]) -> Result<(), NflocError> {
    let series = series_for(fig, plan, t);
    if series.is_empty() {
        return Err(err(stem, "nothing to plot"));
    }
    both!(stem, |a| draw_lines(a, fig, plan, &series))
}

fn draw_heat<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pts: &[(usize, Option<f64>, Option<f64>)],
    side: usize,
    cell: f64,
) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Debug| format!("{e:?}");
    let (main, bar) = area.split_horizontally(SIZE.0 - 150);
    let vals: Vec<f64> =
        pts.iter().filter_map(|p| p.1).filter(|v| v.is_finite() && *v > 0.0).map(f64::log10).collect();
    let (lo, hi) = (
        vals.iter().copied().fold(f64::INFINITY, f64::min),
        vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let colour = |v: Option<f64>| match v.filter(|v| v.is_finite() && *v > 0.0) {
        Some(v) => ViridisRGB::get_color_normalized(v.log10(), lo, hi.max(lo + 1e-12)),
        None => RGBColor(200, 200, 200),
    };
    let mut c = ChartBuilder::on(&main)
        .caption(title(Figure::Heatmap), ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..20.0, -10.0..10.0)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .disable_mesh()
        .draw()
        .map_err(|x| e(&x))?;
    c.draw_series(pts.iter().map(|&(i, k, _)| {
        let (xi, yi) = (i / side, i % side);
        let (x, y) = (xi as f64 * cell, -10.0 + yi as f64 * cell);
        Rectangle::new([(x, y), (x + cell, y + cell)], colour(k).filled())
    }))
    .map_err(|x| e(&x))?;
    let f = super::experiments::HEATMAP_FOCUS.to_cartesian();
    c.draw_series(std::iter::once(Cross::new(
        (f.x_m, f.y_m),
        8,
        ShapeStyle { color: RED.to_rgba(), filled: false, stroke_width: 3 },
    )))
    .map_err(|x| e(&x))?;
    // Colour bar: log10 PEB.
    let mut b = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(66)
        .y_label_area_size(70)
        .caption("log10 PEB [m]", ("sans-serif", 16))
        .build_cartesian_2d(0.0..1.0, lo..hi.max(lo + 1e-12))
        .map_err(|x| e(&x))?;
    b.configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|x| e(&x))?;
    let steps = 100;
    b.draw_series((0..steps).map(|j| {
        let v0 = lo + (hi - lo) * j as f64 / steps as f64;
        let v1 = lo + (hi - lo) * (j + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, v0), (1.0, v1)],
            ViridisRGB::get_color_normalized(v0, lo, hi.max(lo + 1e-12)).filled(),
        )
    }))
    .map_err(|x| e(&x))?;
    Ok(())
}

/// The heatmap.
pub(crate) fn heatmap(
    stem: &Path,
    pts: &[(usize, Option<f64>, Option<f64>)],
    side: usize,
    cell: f64,
) -> Result<(), NflocError> {
    both!(stem, |a| draw_heat(a, pts, side, cell))
}

fn draw_track<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[&Row],
    schemes: &[String],
    truth: &[[f64; 2]],
) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Debug| format!("{e:?}");
    let mut all: Vec<[f64; 2]> = truth.to_vec();
    for r in rows {
        if let Some(v) =
            r.extra.as_ref().and_then(|v| serde_json::from_value::<Vec<[f64; 2]>>(v.clone()).ok())
        {
            all.extend(v);
        }
    }
    let pad = 0.3;
    let (x0, x1) = (
        all.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min) - pad,
        all.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max) + pad,
    );
    let (y0, y1) = (
        all.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min) - pad,
        all.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max) + pad,
    );
    let mut c = ChartBuilder::on(area)
        .caption(title(Figure::Track), ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .draw()
        .map_err(|x| e(&x))?;
    let black = ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 3 };
    c.draw_series(truth.iter().map(|p| Cross::new((p[0], p[1]), 10, black)))
        .map_err(|x| e(&x))?
        .label("true positions")
        .legend(move |(x, y)| Cross::new((x + 10, y), 6, black));
    for (s, name) in schemes.iter().enumerate() {
        let col = Palette99::pick(s).to_rgba();
        let style = ShapeStyle { color: col, filled: false, stroke_width: 2 };
        let mine: Vec<Vec<[f64; 2]>> = rows
            .iter()
            .filter(|r| r.scheme == s)
            .filter_map(|r| r.extra.as_ref().and_then(|v| serde_json::from_value(v.clone()).ok()))
            .collect();
        for k in 0..truth.len() {
            let path: Vec<(f64, f64)> =
                mine.iter().filter_map(|st| st.get(k)).map(|p| (p[0], p[1])).collect();
            let ser = c.draw_series(LineSeries::new(path.clone(), style)).map_err(|x| e(&x))?;
            if k == 0 {
                ser.label(name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            }
            c.draw_series(path.iter().map(|&p| Circle::new(p, 4, style.filled()))).map_err(|x| e(&x))?;
        }
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|x| e(&x))?;
    Ok(())
}

/// The track figure (estimates in the plane).
pub(crate) fn track(
    stem: &Path,
    rows: &[&Row],
    schemes: &[String],
    truth: &[[f64; 2]],
) -> Result<(), NflocError> {
    both!(stem, |a| draw_track(a, rows, schemes, truth))
}
