//! SVG plots: floor plans with true and estimated paths.

use anyhow::{Result, anyhow};
use lodestone_core::event::{PositionEstimate, Waypoint};
use lodestone_core::geometry::{Aabb, FloorPlan, Vec2, WallKind};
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
/// Colour of dense truth paths.
pub const TRUE_PATH: RGBColor = RGBColor(44, 160, 44);

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("plotting: {e}")
}

/// How a layer is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    /// Dots joined by a thin line.
    Dots,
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
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart.configure_mesh().disable_mesh().x_desc("x east (m)").y_desc("y north (m)").draw().map_err(err)?;
    for w in plan.walls().iter().filter(|w| w.segment.touches_box(lo, hi)) {
        let (color, width) = match w.kind {
            WallKind::Hard => (HARD, 2),
            WallKind::Soft => (SOFT, 1),
        };
        chart
            .draw_series(LineSeries::new(
                [(w.segment.a.x, w.segment.a.y), (w.segment.b.x, w.segment.b.y)],
                color.stroke_width(width),
            ))
            .map_err(err)?;
    }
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

/// Draws the waypoints (red, joined in time order) and the estimated path (blue), zoomed onto
/// the walk.
pub fn plot_trace(
    plan: &FloorPlan,
    waypoints: &[Waypoint],
    estimates: &[PositionEstimate],
    title: &str,
    path: &Path,
) -> Result<()> {
    let layers = [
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
    plot_layers(plan, &layers, title, true, path)
}
