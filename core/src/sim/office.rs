//! The built-in `office` floor: 40 m × 25 m with a corridor, rooms with doors, and a hall.
//!
//! ```text
//!  y=25 ┌─────┬─────┬─────┬─────┬─────┐──────────┐
//!       │ N1  │ N2  │ N3  │ N4  │ N5  │   hall   │
//!  y=13 └──▯──┴──▯──┴──▯──┴──▯──┴──▯──┘  (desk,  │
//!            corridor (y 10..13)          column) │
//!  y=10 ┌───▯───┬───▯───┬───▯───┬───▯───┐        │
//!       │  S1   │  S2   │  S3   │  S4   │        │
//!  y=0  └───────┴───────┴───────┴───────┘────────┘
//!       x=0                            x=30     x=40
//! ```
//! Doors (▯) are 1 m gaps. The hall holds a reception desk (a soft wall: people lean over
//! it) and a structural column (hard).

use crate::geometry::{Area, FloorPlan, Polygon, Segment, Vec2, Wall, WallKind};
use alloc::vec;
use alloc::vec::Vec;

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Vec2> {
    vec![Vec2::new(x0, y0), Vec2::new(x1, y0), Vec2::new(x1, y1), Vec2::new(x0, y1)]
}

fn hard(ax: f64, ay: f64, bx: f64, by: f64) -> Wall {
    Wall { segment: Segment::new(Vec2::new(ax, ay), Vec2::new(bx, by)), kind: WallKind::Hard }
}

/// A horizontal wall at `y` from `x0` to `x1` with 1 m doors centred at `doors`.
fn wall_with_doors(y: f64, x0: f64, x1: f64, doors: &[f64], out: &mut Vec<Wall>) {
    let mut x = x0;
    for &d in doors {
        out.push(hard(x, y, d - 0.5, y));
        x = d + 0.5;
    }
    out.push(hard(x, y, x1, y));
}

/// Builds the office plan.
pub fn office_plan() -> FloorPlan {
    let mut lines = Vec::new();
    // North rooms: 5 × 6 m, doors onto the corridor.
    wall_with_doors(13.0, 0.0, 30.0, &[3.0, 9.0, 15.0, 21.0, 27.0], &mut lines);
    for x in [6.0, 12.0, 18.0, 24.0] {
        lines.push(hard(x, 13.0, x, 25.0));
    }
    lines.push(hard(30.0, 13.0, 30.0, 25.0));
    // South rooms: 4 × 7.5 m.
    wall_with_doors(10.0, 0.0, 30.0, &[3.75, 11.25, 18.75, 26.25], &mut lines);
    for x in [7.5, 15.0, 22.5] {
        lines.push(hard(x, 0.0, x, 10.0));
    }
    lines.push(hard(30.0, 0.0, 30.0, 10.0));
    let areas = vec![
        Area {
            name: "reception desk".into(),
            kind: WallKind::Soft,
            polygon: Polygon { exterior: rect(33.0, 4.0, 37.0, 5.5), holes: vec![] },
        },
        Area {
            name: "column".into(),
            kind: WallKind::Hard,
            polygon: Polygon { exterior: rect(35.0, 18.0, 35.8, 18.8), holes: vec![] },
        },
    ];
    let outline = vec![Polygon { exterior: rect(0.0, 0.0, 40.0, 25.0), holes: vec![] }];
    // The plan is a constant: its validation cannot fail.
    match FloorPlan::new("office".into(), outline, areas, lines) {
        Ok(p) => p,
        Err(e) => panic!("built-in office plan is invalid: {e}"),
    }
}
