//! SVG plots: floor plans with true and estimated paths.

use anyhow::{Result, anyhow};
use lodestone_core::event::{PositionEstimate, Waypoint};
use lodestone_core::geometry::{Aabb, FloorPlan, Vec2, WallKind};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

const HARD: RGBColor = RGBColor(30, 30, 30);
const SOFT: RGBColor = RGBColor(170, 170, 170);
/// Colour of ground truth.
pub const TRUTH: RGBColor = RGBColor(214, 39, 40);
/// Colour of the estimate.
pub const ESTIMATE: RGBColor = RGBColor(31, 119, 180);
/// Colour of a baseline estimate.
pub const BASELINE: RGBColor = RGBColor(255, 127, 14);
/// Colour of dead reckoning shown beside a filter.
pub const ODOMETRY: RGBColor = RGBColor(148, 103, 189);
/// Colour of dense truth paths.
pub const TRUE_PATH: RGBColor = RGBColor(44, 160, 44);

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("plotting: {e}")
}

type PlanChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A titled chart in metres over the view `[lo, hi]`, with the axes drawn.
fn plan_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: &str,
    lo: Vec2,
    hi: Vec2,
) -> Result<PlanChart<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(lo.x..hi.x, lo.y..hi.y)
        .map_err(err)?;
    chart.configure_mesh().disable_mesh().x_desc("x east (m)").y_desc("y north (m)").draw().map_err(err)?;
    Ok(chart)
}

/// The plan's walls that touch the view: hard ones dark and thick, soft ones in `soft`.
fn draw_walls(chart: &mut PlanChart, plan: &FloorPlan, lo: Vec2, hi: Vec2, soft: RGBColor) -> Result<()> {
    for w in plan.walls().iter().filter(|w| w.segment.touches_box(lo, hi)) {
        let (color, width) = match w.kind {
            WallKind::Hard => (HARD, 2),
            WallKind::Soft => (soft, 1),
        };
        chart
            .draw_series(LineSeries::new(
                [(w.segment.a.x, w.segment.a.y), (w.segment.b.x, w.segment.b.y)],
                color.stroke_width(width),
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// How a layer is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    /// Dots joined by a thin line.
    Dots,
    /// Small unjoined points (particle clouds).
    Points,
}

/// One set of points to draw over the plan.
#[derive(Debug, Clone)]
pub struct Layer {
    pub label: String,
    pub points: Vec<Vec2>,
    pub color: RGBColor,
    pub style: Style,
}

/// Draws the plan and the layers. `zoom` fits the view to the layers (with margin) instead of
/// the whole plan; the view always holds every layer point (plotters does not clip).
pub fn plot_layers(plan: &FloorPlan, layers: &[Layer], title: &str, zoom: bool, path: &Path) -> Result<()> {
    let mut b = Aabb::EMPTY;
    layers.iter().flat_map(|l| &l.points).filter(|p| p.is_finite()).for_each(|p| b.extend(*p));
    let margin = if zoom && !b.is_empty() {
        12.0_f64.max(0.5 * (30.0 - b.width().min(b.height())))
    } else {
        let plan_bounds = plan.bounds();
        b.extend(plan_bounds.min);
        b.extend(plan_bounds.max);
        1.0
    };
    let (x0, x1, y0, y1) = (b.min.x - margin, b.max.x + margin, b.min.y - margin, b.max.y + margin);
    let (lo, hi) = (Vec2::new(x0, y0), Vec2::new(x1, y1));
    let width_px = 1000u32;
    let height_px = ((width_px as f64 - 80.0) * (y1 - y0) / (x1 - x0) + 110.0).clamp(200.0, 2400.0) as u32;
    let root = SVGBackend::new(path, (width_px, height_px)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = plan_chart(&root, title, lo, hi)?;
    draw_walls(&mut chart, plan, lo, hi, SOFT)?;
    for l in layers {
        let color = l.color;
        let pts = l.points.iter().map(|p| (p.x, p.y));
        match l.style {
            Style::Line => {
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(err)?
                    .label(l.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
            Style::Points => {
                chart
                    .draw_series(pts.map(|p| Circle::new(p, 1, color.mix(0.5).filled())))
                    .map_err(err)?
                    .label(l.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 2, color.filled()));
            }
            Style::Dots => {
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(1))).map_err(err)?;
                chart
                    .draw_series(pts.map(|p| Circle::new(p, 4, color.filled())))
                    .map_err(err)?
                    .label(l.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Draws the waypoints (red, joined in time order), the estimated path (blue) and, when given,
/// particle clouds (green points), zoomed onto
/// the walk.
pub fn plot_trace(
    plan: &FloorPlan,
    waypoints: &[Waypoint],
    estimates: &[PositionEstimate],
    clouds: &[Vec<Vec2>],
    title: &str,
    path: &Path,
) -> Result<()> {
    let cloud = Layer {
        label: "particles at the waypoints".into(),
        points: clouds.iter().flatten().copied().collect(),
        color: TRUE_PATH,
        style: Style::Points,
    };
    let mut layers = vec![
        Layer {
            label: "estimate".into(),
            points: estimates.iter().map(|e| Vec2::new(e.x_m, e.y_m)).collect(),
            color: ESTIMATE,
            style: Style::Line,
        },
        Layer {
            label: "waypoints (truth)".into(),
            points: waypoints.iter().map(|w| Vec2::new(w.x_m, w.y_m)).collect(),
            color: TRUTH,
            style: Style::Dots,
        },
    ];
    if !cloud.points.is_empty() {
        layers.insert(0, cloud);
    }
    plot_layers(plan, &layers, title, true, path)
}

/// Viridis-like colour map: `t` in 0..1 from dark blue through green to yellow.
pub fn colormap(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 6] = [
        (68.0, 1.0, 84.0),
        (65.0, 68.0, 135.0),
        (42.0, 120.0, 142.0),
        (34.0, 168.0, 132.0),
        (122.0, 209.0, 81.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let m = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

/// A scalar field on a regular grid, for [`plot_heatmap`].
#[derive(Debug, Clone)]
pub struct Heatmap {
    pub origin: Vec2,
    pub cell_m: f64,
    pub nx: usize,
    pub ny: usize,
    /// Row-major from the south-west; NaN cells are left blank.
    pub values: Vec<f64>,
    /// Colour scale limits (`None`: the values' own range).
    pub range: Option<(f64, f64)>,
    pub unit: String,
}

/// Colour levels of a heat map: runs of equal level along a row are drawn as one rectangle,
/// which keeps the SVG small.
const HEAT_LEVELS: f64 = 64.0;

/// Draws a heat map over the floor plan (walls on top) with a colour bar, as SVG.
pub fn plot_heatmap(plan: &FloorPlan, map: &Heatmap, title: &str, path: &Path) -> Result<()> {
    let b = plan.bounds();
    let (w, h) = (b.width().max(1.0), b.height().max(1.0));
    let width_px = 1100u32;
    let height_px = ((width_px as f64 - 200.0) * h / w + 110.0).clamp(250.0, 2400.0) as u32;
    let root = SVGBackend::new(path, (width_px, height_px)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 as i32 - 110);
    let (x0, x1, y0, y1) = (b.min.x - 1.0, b.max.x + 1.0, b.min.y - 1.0, b.max.y + 1.0);
    let (view_lo, view_hi) = (Vec2::new(x0, y0), Vec2::new(x1, y1));
    let finite = map.values.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = map
        .range
        .unwrap_or_else(|| finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), v| (a.min(v), c.max(v))));
    let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (0.0, 1.0) };
    let mut chart = plan_chart(&main, title, view_lo, view_hi)?;
    let level = |v: f64| -> Option<u32> {
        v.is_finite().then(|| (((v - lo) / (hi - lo)).clamp(0.0, 1.0) * (HEAT_LEVELS - 1.0)).round() as u32)
    };
    let mut rects = Vec::new();
    for j in 0..map.ny {
        let cy = map.origin.y + j as f64 * map.cell_m;
        let mut i = 0;
        while i < map.nx {
            let Some(l) = level(map.values[j * map.nx + i]) else {
                i += 1;
                continue;
            };
            let start = i;
            while i + 1 < map.nx && level(map.values[j * map.nx + i + 1]) == Some(l) {
                i += 1;
            }
            let (xa, xb) =
                (map.origin.x + start as f64 * map.cell_m, map.origin.x + (i + 1) as f64 * map.cell_m);
            // Only what is in view (plotters does not clip).
            // A little overlap with the next row and cell hides anti-aliasing seams.
            let o = 0.15 * map.cell_m;
            let (xa, xb, ya, yb) = (xa.max(x0), (xb + o).min(x1), cy.max(y0), (cy + map.cell_m + o).min(y1));
            if xb > xa && yb > ya {
                rects.push(Rectangle::new(
                    [(xa, ya), (xb, yb)],
                    colormap(l as f64 / (HEAT_LEVELS - 1.0)).filled(),
                ));
            }
            i += 1;
        }
    }
    chart.draw_series(rects).map_err(err)?;
    // Soft walls light, so that they show over dark and bright colours alike.
    draw_walls(&mut chart, plan, view_lo, view_hi, RGBColor(235, 235, 235))?;
    // Colour bar.
    let (_, bh) = bar.dim_in_pixel();
    let (top, bottom) = (50i32, bh as i32 - 50);
    let steps = 100;
    for k in 0..steps {
        let t = k as f64 / (steps - 1) as f64;
        let y = bottom - ((bottom - top) as f64 * t) as i32;
        bar.draw(&Rectangle::new([(10, y - 4), (35, y + 4)], colormap(t).filled())).map_err(err)?;
    }
    let style = ("sans-serif", 14).into_font();
    bar.draw(&Text::new(format!("{hi:.1}"), (40, top - 6), style.clone())).map_err(err)?;
    bar.draw(&Text::new(format!("{lo:.1}"), (40, bottom - 6), style.clone())).map_err(err)?;
    bar.draw(&Text::new(map.unit.clone(), (10, (top - 30).max(0)), style)).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
