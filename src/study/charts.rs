//! Study charts, each written as PNG and SVG with plotters. Text uses DejaVu Sans, compiled
//! into the binary (`assets/fonts`), so a chart looks the same on a machine without fonts.

use crate::study::metrics;
use crate::study::spec::Reference;
use crate::study::VariantResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

const FONT: &str = "sans-serif";
const WIDTH: u32 = 1400;
const HEIGHT: u32 = 560;

/// A line of a chart: legend text, points, colour index.
pub struct Line<'a> {
    /// Legend text.
    pub label: &'a str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Colour index into the palette.
    pub color: usize,
    /// Dashed instead of solid.
    pub dashed: bool,
}

/// One panel: title, axis labels, lines, log-scaled x.
pub struct Panel<'a> {
    /// Title above the panel.
    pub title: String,
    /// x axis label.
    pub x_label: &'a str,
    /// y axis label.
    pub y_label: &'a str,
    /// The lines.
    pub lines: Vec<Line<'a>>,
    /// Scatter points: (x, y, colour, highlighted, label).
    pub points: Vec<(f64, f64, usize, bool, String)>,
    /// Log scale on x.
    pub log_x: bool,
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The font is compiled in and known to be valid; a failure here is a build defect.
        plotters::style::register_font(FONT, FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("embedded DejaVuSans.ttf is not a valid font"));
    });
}

/// The colour of line or point `i`: the colour-blind-safe palette of Okabe & Ito (2008), with
/// grey for its yellow (unreadable on white), then five darker hues, so that a study of up to
/// 13 variants (the beta sweep) draws no two in the same colour; cycled beyond.
fn color(i: usize) -> RGBColor {
    const P: [RGBColor; 13] = [
        RGBColor(0, 0, 0),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(0, 158, 115),
        RGBColor(213, 94, 0),
        RGBColor(0, 114, 178),
        RGBColor(204, 121, 167),
        RGBColor(150, 150, 150),
        RGBColor(117, 112, 179),
        RGBColor(140, 86, 75),
        RGBColor(128, 128, 0),
        RGBColor(153, 0, 0),
        RGBColor(0, 128, 128),
    ];
    P[i % P.len()]
}

/// Writes `panels` side by side as `dir/name.png` and `dir/name.svg`; returns both paths.
pub fn write(dir: &Path, name: &str, panels: &[Panel]) -> Result<Vec<PathBuf>, String> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let png = dir.join(format!("{name}.png"));
    let svg = dir.join(format!("{name}.svg"));
    let tmp_png = dir.join(format!(".{name}.tmp.png"));
    let tmp_svg = dir.join(format!(".{name}.tmp.svg"));
    {
        let root = BitMapBackend::new(&tmp_png, (WIDTH, HEIGHT)).into_drawing_area();
        draw(&root, panels).map_err(|e| format!("{}: {e}", png.display()))?;
        root.present()
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    {
        let root = SVGBackend::new(&tmp_svg, (WIDTH, HEIGHT)).into_drawing_area();
        draw(&root, panels).map_err(|e| format!("{}: {e}", svg.display()))?;
        root.present()
            .map_err(|e| format!("{}: {e}", svg.display()))?;
    }
    for (t, f) in [(&tmp_png, &png), (&tmp_svg, &svg)] {
        std::fs::rename(t, f).map_err(|e| format!("{}: {e}", f.display()))?;
    }
    Ok(vec![png, svg])
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(areas) {
        draw_panel(&area, panel)?;
    }
    Ok(())
}

fn bounds(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let all = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter().copied())
        .chain(panel.points.iter().map(|p| (p.0, p.1)))
        .filter(|p| p.0.is_finite() && p.1.is_finite() && (!panel.log_x || p.0 > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a {
            0.05 * (b - a)
        } else {
            0.5 * a.abs().max(1e-9)
        };
        (a - d, b + d)
    };
    let x = if panel.log_x {
        (x0 / 1.3, x1 * 1.3)
    } else {
        (x0, if x1 > x0 { x1 } else { x0 + 1.0 })
    };
    (x, pad(y0, y1))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = bounds(panel);
    // A long title (one naming the variants left off) shrinks to fit the panel: DejaVu Sans
    // averages about 0.55 of its size per character.
    let width = area.dim_in_pixel().0 as f64;
    let size = 20.0f64.min((width - 24.0) / (0.55 * panel.title.chars().count().max(1) as f64));
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.title, (FONT, size))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72);
    if panel.log_x {
        let mut chart = builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .draw()?;
        series(&mut chart, panel)?;
    } else {
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .draw()?;
        series(&mut chart, panel)?;
    }
    Ok(())
}

fn series<'a, DB, X>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, plotters::coord::types::RangedCoordf64>>,
    panel: &Panel,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
{
    let mut legend = false;
    for line in &panel.lines {
        let c = color(line.color);
        let style = c.stroke_width(2);
        let pts = line.points.iter().copied().filter(|p| p.1.is_finite());
        let drawn = if line.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 8, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(pts, style))?
        };
        if !line.label.is_empty() {
            legend = true;
            drawn.label(line.label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
            });
        }
    }
    for (x, y, c, highlighted, label) in &panel.points {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        let col = color(*c);
        let size = if *highlighted { 7 } else { 5 };
        let style = if *highlighted {
            col.filled()
        } else {
            col.stroke_width(2)
        };
        chart.draw_series(std::iter::once(Circle::new((*x, *y), size, style)))?;
        if !label.is_empty() {
            // Beside the marker (pixels right and up), not on it.
            chart.draw_series(std::iter::once(
                EmptyElement::at((*x, *y))
                    + Text::new(
                        label.clone(),
                        (size as i32 + 3, -6),
                        (FONT, 12).into_font().color(&col),
                    ),
            ))?;
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}

/// Time series of one quantity for every variant.
fn over_time<'a>(
    results: &'a [VariantResult],
    pick: impl Fn(&VariantResult) -> Vec<(f64, f64)>,
) -> Vec<Line<'a>> {
    results
        .iter()
        .enumerate()
        .map(|(k, r)| Line {
            label: &r.label,
            points: pick(r),
            color: k,
            dashed: false,
        })
        .collect()
}

fn zip(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    t.iter().copied().zip(y.iter().copied()).collect()
}

/// Fig. 11: total and kinetic energy over time.
pub fn energy(dir: &Path, title: &str, results: &[VariantResult]) -> Result<Vec<PathBuf>, String> {
    write(
        dir,
        "energy",
        &[
            Panel {
                title: format!("{title}: total energy of the fluid"),
                x_label: "time (s)",
                y_label: "kinetic + potential (+ micropolar spin) (J)",
                lines: over_time(results, |r| zip(&r.series.time, &r.series.total)),
                points: vec![],
                log_x: false,
            },
            Panel {
                title: format!("{title}: kinetic energy"),
                x_label: "time (s)",
                y_label: "linear kinetic energy (J)",
                lines: over_time(results, |r| zip(&r.series.time, &r.series.kinetic)),
                points: vec![],
                log_x: false,
            },
        ],
    )
}

/// Fig. 12: linear against rotational kinetic energy over time (rotational dashed).
pub fn energy_split(
    dir: &Path,
    title: &str,
    results: &[VariantResult],
) -> Result<Vec<PathBuf>, String> {
    let ratio = over_time(results, |r| {
        r.series
            .time
            .iter()
            .zip(r.series.kinetic.iter().zip(&r.series.rotational))
            .map(|(&t, (&k, &w))| (t, if k > 0.0 { w / k } else { f64::NAN }))
            .collect()
    });
    let mut lines = Vec::new();
    for (k, r) in results.iter().enumerate() {
        lines.push(Line {
            label: &r.label,
            points: zip(&r.series.time, &r.series.kinetic),
            color: k,
            dashed: false,
        });
        lines.push(Line {
            label: "",
            points: zip(&r.series.time, &r.series.rotational),
            color: k,
            dashed: true,
        });
    }
    write(
        dir,
        "energy_split",
        &[
            Panel {
                title: format!("{title}: linear (solid) and rotational (dashed) energy"),
                x_label: "time (s)",
                y_label: "energy (J)",
                lines,
                points: vec![],
                log_x: false,
            },
            Panel {
                title: "rotational / linear kinetic energy".into(),
                x_label: "time (s)",
                y_label: "ratio",
                lines: ratio,
                points: vec![],
                log_x: false,
            },
        ],
    )
}

/// Fig. 7: kinetic energy and vorticity over time across a sweep.
pub fn sweep(dir: &Path, title: &str, results: &[VariantResult]) -> Result<Vec<PathBuf>, String> {
    write(
        dir,
        "sweep",
        &[
            Panel {
                title: format!("{title}: kinetic energy"),
                x_label: "time (s)",
                y_label: "linear kinetic energy (J)",
                lines: over_time(results, |r| zip(&r.series.time, &r.series.kinetic)),
                points: vec![],
                log_x: false,
            },
            Panel {
                title: format!("{title}: mean vorticity"),
                x_label: "time (s)",
                y_label: "mean |curl v| (1/s)",
                lines: over_time(results, |r| zip(&r.series.time, &r.series.vorticity_mean)),
                points: vec![],
                log_x: false,
            },
        ],
    )
}

/// Fig. 4: vorticity in the wake region over time.
pub fn wake(dir: &Path, title: &str, results: &[VariantResult]) -> Result<Vec<PathBuf>, String> {
    write(
        dir,
        "wake",
        &[
            Panel {
                title: format!("{title}: vorticity in the wake"),
                x_label: "time (s)",
                y_label: "mean |curl v| in the wake box (1/s)",
                lines: over_time(results, |r| {
                    r.wake.iter().map(|&(t, w, _)| (t, w)).collect()
                }),
                points: vec![],
                log_x: false,
            },
            Panel {
                title: "fluid particles in the wake box".into(),
                x_label: "time (s)",
                y_label: "particles",
                lines: over_time(results, |r| {
                    r.wake.iter().map(|&(t, _, n)| (t, n as f64)).collect()
                }),
                points: vec![],
                log_x: false,
            },
        ],
    )
}

/// A point of the speed-accuracy chart.
pub struct SpeedPoint {
    /// Legend group (solver or tool); one colour per group.
    pub group: String,
    /// Short text beside the point.
    pub tag: String,
    /// Wall time per simulated second (s/s).
    pub cost: f64,
    /// Largest compression at the output frames (percent).
    pub density_error: f64,
    /// Martin & Moyce front error (percent), NaN when not measured.
    pub front_error: f64,
}

/// Wall time per simulated second against the largest density error and the front error;
/// the Pareto front of each panel is drawn as a line through its points, which are filled.
pub fn speed_accuracy(
    dir: &Path,
    title: &str,
    points: &[SpeedPoint],
) -> Result<Vec<PathBuf>, String> {
    let groups = groups_of(points.iter().map(|p| p.group.as_str()));
    let panel = |name: String, y_label: &'static str, pick: fn(&SpeedPoint) -> f64| {
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.cost, pick(p))).collect();
        let front = metrics::pareto(&xy);
        let lines = legend_and_front(&groups, front.iter().map(|&i| xy[i]).collect());
        let scatter = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let g = groups.iter().position(|g| *g == p.group).unwrap_or(0);
                (xy[i].0, xy[i].1, g + 1, front.contains(&i), p.tag.clone())
            })
            .collect();
        Panel {
            title: name,
            x_label: "wall seconds per simulated second (log)",
            y_label,
            lines,
            points: scatter,
            log_x: true,
        }
    };
    write(
        dir,
        "speed_accuracy",
        &[
            panel(
                format!("{title}: largest density error at the frames"),
                "max (rho - rho0)/rho0 over frames (%)",
                |p| p.density_error,
            ),
            panel(
                format!("{title}: front vs Martin & Moyce"),
                "mean |Z - Z_MM| / Z_MM for T <= 3 (%)",
                |p| p.front_error,
            ),
        ],
    )
}

/// A variant on the retained-vorticity-against-cost chart.
#[derive(Clone, Debug)]
pub struct VorticityPoint {
    /// Legend group (the turbulence model); one colour per group.
    pub group: String,
    /// Short text beside the point (the variant's label).
    pub tag: String,
    /// Wall time per simulated second (s/s).
    pub cost: f64,
    /// Mean |omega| in the wake box over the frames (1/s), or without a wake box the kinetic
    /// energy at the end over the start.
    pub retained: f64,
    /// The variant gained energy it was never given: kept off the Pareto front.
    pub gains_energy: bool,
}

/// What was retained (mean wake vorticity with `wake`, else the kinetic energy at the end over
/// the start) against wall time per simulated second. The Pareto front (least cost, most
/// retained) is drawn as a line through its points, which are filled: a model is worth its cost
/// where it lies on the front left of the finer plain resolution. Variants that gained energy
/// are named in the title and left off the plot, whose scale they would otherwise set. With a
/// `reference` (the exact answer) it is drawn as a level line, and variants above it stay on the
/// plot but off the front, named in the title: retaining more than the exact flow is an error,
/// not a gain.
pub fn vorticity_cost(
    dir: &Path,
    title: &str,
    points: &[VorticityPoint],
    wake: bool,
    reference: Option<&Reference>,
) -> Result<Vec<PathBuf>, String> {
    let left_out: Vec<&str> = points
        .iter()
        .filter(|p| p.gains_energy)
        .map(|p| p.tag.as_str())
        .collect();
    let points: Vec<VorticityPoint> = points.iter().filter(|p| !p.gains_energy).cloned().collect();
    let points = points.as_slice();
    let groups = groups_of(points.iter().map(|p| p.group.as_str()));
    let above = |p: &VorticityPoint| reference.is_some_and(|r| p.retained > r.value);
    let overshoot: Vec<&str> = points
        .iter()
        .filter(|p| above(p))
        .map(|p| p.tag.as_str())
        .collect();
    // Minimise cost and maximise what is retained: the front of (cost, -retained), over the
    // variants that stay at or below the exact answer.
    let eligible: Vec<usize> = (0..points.len()).filter(|&i| !above(&points[i])).collect();
    let negated: Vec<(f64, f64)> = eligible
        .iter()
        .map(|&i| (points[i].cost, -points[i].retained))
        .collect();
    let front: Vec<usize> = metrics::pareto(&negated)
        .into_iter()
        .map(|k| eligible[k])
        .collect();
    let mut lines = legend_and_front(
        &groups,
        front
            .iter()
            .map(|&i| (points[i].cost, points[i].retained))
            .collect(),
    );
    if let Some(r) = reference {
        let (lo, hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.cost), hi.max(p.cost))
        });
        if lo.is_finite() {
            lines.push(Line {
                label: &r.label,
                // Past the outermost points, so that a lone point still shows the line.
                points: vec![(lo / 1.2, r.value), (hi * 1.2, r.value)],
                color: groups.len() + 1,
                dashed: false,
            });
        }
    }
    let scatter = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let g = groups.iter().position(|g| *g == p.group).unwrap_or(0);
            (p.cost, p.retained, g + 1, front.contains(&i), p.tag.clone())
        })
        .collect();
    let (what, y_label) = if wake {
        (
            "retained wake vorticity",
            "mean |curl v| in the wake box (1/s)",
        )
    } else {
        (
            "retained kinetic energy",
            "kinetic energy at the end / at the start",
        )
    };
    let mut notes = Vec::new();
    if !left_out.is_empty() {
        notes.push(format!("not shown: {}", left_out.join(", ")));
    }
    if let (Some(r), false) = (reference, overshoot.is_empty()) {
        notes.push(format!("above the {}: {}", r.label, overshoot.join(", ")));
    }
    let note = if notes.is_empty() {
        String::new()
    } else {
        format!(" ({})", notes.join("; "))
    };
    write(
        dir,
        "vorticity_cost",
        &[Panel {
            title: format!("{title}: {what} against cost{note}"),
            x_label: "wall seconds per simulated second (log)",
            y_label,
            lines,
            points: scatter,
            log_x: true,
        }],
    )
}

/// The distinct legend groups of a scatter chart, in first-seen order.
fn groups_of<'a>(groups: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for g in groups {
        if !out.contains(&g) {
            out.push(g);
        }
    }
    out
}

/// One legend entry per group (colour k + 1, no points of its own: the scatter draws them) and
/// the dashed Pareto-front line through `front`.
fn legend_and_front<'a>(groups: &[&'a str], front: Vec<(f64, f64)>) -> Vec<Line<'a>> {
    let mut lines: Vec<Line> = groups
        .iter()
        .enumerate()
        .map(|(k, g)| Line {
            label: g,
            points: vec![],
            color: k + 1,
            dashed: false,
        })
        .collect();
    lines.push(Line {
        label: "Pareto front",
        points: front,
        color: 0,
        dashed: true,
    });
    lines
}
