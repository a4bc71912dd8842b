//! SVG plots: floor plans with true and estimated paths.

use anyhow::{Result, anyhow};
use lodestone_core::event::{PositionEstimate, Waypoint};
use lodestone_core::geometry::{FloorPlan, Vec2, WallKind};
use plotters::prelude::*;
use std::path::Path;

const HARD: RGBColor = RGBColor(30, 30, 30);
const SOFT: RGBColor = RGBColor(170, 170, 170);
const TRUTH: RGBColor = RGBColor(214, 39, 40);
const ESTIMATE: RGBColor = RGBColor(31, 119, 180);

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("plotting: {e}")
}

/// Draws the plan, the waypoints (red, joined in time order) and the estimated path (blue).
pub fn plot_trace(
    plan: &FloorPlan,
    waypoints: &[Waypoint],
    estimates: &[PositionEstimate],
    title: &str,
    path: &Path,
) -> Result<()> {
    // Zoom onto the walk (with some surroundings); the whole plan when there is no walk.
    let mut b = lodestone_core::geometry::Aabb::EMPTY;
    waypoints.iter().for_each(|w| b.extend(Vec2::new(w.x_m, w.y_m)));
    estimates.iter().for_each(|e| b.extend(Vec2::new(e.x_m, e.y_m)));
    let margin = if b.is_empty() {
        b = plan.bounds();
        2.0
    } else {
        12.0_f64.max(0.5 * (30.0 - b.width().min(b.height())))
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
    chart
        .draw_series(LineSeries::new(estimates.iter().map(|e| (e.x_m, e.y_m)), ESTIMATE.stroke_width(2)))
        .map_err(err)?
        .label("estimate")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ESTIMATE.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(waypoints.iter().map(|w| (w.x_m, w.y_m)), TRUTH.stroke_width(1)))
        .map_err(err)?
        .label("waypoints (truth)")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, TRUTH.filled()));
    chart
        .draw_series(waypoints.iter().map(|w| Circle::new((w.x_m, w.y_m), 4, TRUTH.filled())))
        .map_err(err)?;
    if let Some(first) = waypoints.first() {
        chart
            .draw_series(std::iter::once(Circle::new((first.x_m, first.y_m), 7, TRUTH.stroke_width(2))))
            .map_err(err)?;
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
