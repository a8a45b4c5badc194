//! The walk's figures, in the style of the paper's Fig. 3 and 4: CoM phase
//! portraits x–ẋ and y–ẏ of the last steps with the planner's predicted path
//! after each switch and its planned reversal; the footsteps from above,
//! planned against landed, with the CoM path and the goal; the CoM height
//! against the surface; the joint and spring torques; on uneven terrain, the
//! paper's Fig. 3 view: the CoM height and the footsteps over the ground
//! along the direction of travel, the whole run.

use std::path::Path;

use anyhow::{Result, bail};
use plotters::prelude::*;
use pointfoot_plugins::HeightSurface;
use pointfoot_plugins::pip::{self, PipState};

use super::{Sample, Trace};

/// How many steps the phase portraits show.
pub const PORTRAIT_STEPS: usize = 4;

fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        if v.is_finite() { (a.min(v), b.max(v)) } else { (a, b) }
    });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let p = pad * (hi - lo).max(1e-3);
    (lo - p, hi + p)
}

/// Writes `phase_x.png`, `phase_y.png`, `footsteps.png`, `height.png` and
/// `torques.png` into `dir`, and `profile.png` when the terrain is not flat.
pub fn write(
    dir: &Path,
    trace: &Trace,
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
) -> Result<()> {
    if trace.recent.is_empty() {
        bail!("nothing to plot: the run recorded no samples");
    }
    std::fs::create_dir_all(dir)?;
    portraits(dir, trace, surface)?;
    footsteps(dir, trace)?;
    height(dir, trace)?;
    torques(dir, trace)?;
    if terrain.flat_height().is_none() {
        profile(dir, trace, surface, terrain)?;
    }
    Ok(())
}

/// The whole run seen from the side, along the axis the CoM travelled
/// most: above, the true CoM height against the CoM surface; below, the
/// ground under the CoM and where each foot landed. Each panel has its own
/// scale, so millimetres of tracking error stay visible.
fn profile(
    dir: &Path,
    trace: &Trace,
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
) -> Result<()> {
    let spread = |k: usize| {
        let (lo, hi) = range(trace.path.iter().map(|p| p[k]), 0.0);
        hi - lo
    };
    let k = if spread(0) >= spread(1) { 0 } else { 1 };
    let x_desc = format!("{} (m)", ["x", "y"][k]);
    let s = |p: &[f64; 3]| p[k];
    let (s0, s1) = range(trace.path.iter().map(s), 0.05);
    let com: Vec<(f64, f64)> = trace.path.iter().map(|p| (s(p), p[2])).collect();
    let target: Vec<(f64, f64)> =
        trace.path.iter().map(|p| (s(p), surface.height(p[0], p[1]))).collect();
    let ground: Vec<(f64, f64)> =
        trace.path.iter().map(|p| (s(p), terrain.height(p[0], p[1]))).collect();
    let feet: Vec<(f64, f64)> = trace.steps.iter().map(|r| (r.landed[k], r.landed[2])).collect();
    let path = dir.join("profile.png");
    let root = BitMapBackend::new(&path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled("The whole run from the side", ("sans-serif", 20))?;
    let (upper, lower) = root.split_vertically(350);

    let (z0, z1) = range(com.iter().chain(&target).map(|p| p.1), 0.1);
    let mut chart = ChartBuilder::on(&upper)
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(s0..s1, z0..z1)?;
    chart.configure_mesh().x_desc(x_desc.as_str()).y_desc("CoM z (m)").draw()?;
    chart
        .draw_series(LineSeries::new(target, BLACK.stroke_width(1)))?
        .label("CoM surface h(x, y)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(com, BLUE.stroke_width(2)))?
        .label(format!("CoM z ({})", trace.source()))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;

    let (g0, g1) = range(ground.iter().chain(&feet).map(|p| p.1), 0.15);
    let mut chart = ChartBuilder::on(&lower)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(s0..s1, g0..g1)?;
    chart.configure_mesh().x_desc(x_desc.as_str()).y_desc("ground z (m)").draw()?;
    chart
        .draw_series(LineSeries::new(ground, BLACK.stroke_width(2)))?
        .label("ground under the CoM")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .draw_series(feet.iter().map(|&p| Cross::new(p, 4, RED.filled())))?
        .label(format!("foot landed ({} foot centre)", trace.source()))
        .legend(|(x, y)| Cross::new((x + 10, y), 4, RED.filled()));
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}

fn portraits(dir: &Path, trace: &Trace, surface: &dyn HeightSurface) -> Result<()> {
    let t0 = trace.recent.front().map_or(0.0, |s| s.t);
    let inside: Vec<_> = trace.steps.iter().filter(|s| s.switch_time >= t0).copied().collect();
    let steps = &inside[inside.len().saturating_sub(PORTRAIT_STEPS + 1)..];
    if steps.len() < 2 {
        return Ok(());
    }
    for (axis, name) in [(0usize, "x"), (1, "y")] {
        let pos = |s: &PipState| if axis == 0 { s.x } else { s.y };
        let vel = |s: &PipState| if axis == 0 { s.xd } else { s.yd };
        let mut actual: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut predictions: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut marks = Vec::new();
        for w in steps.windows(2) {
            let (a, b) = (w[0], w[1]);
            actual.push(
                trace
                    .recent
                    .iter()
                    .filter(|s| s.t >= a.switch_time && s.t < b.switch_time)
                    .map(|s| (s.com[axis], s.com_velocity[axis]))
                    .collect(),
            );
            // The plan made during step b's swing predicted the switch into b.
            if let (Some(sw), Some(foot)) = (b.planned_switch, b.planned_footstep) {
                let t_rev = trace.t_reversal[axis];
                let path =
                    pip::path(surface, &foot, &sw, t_rev.max(trace.t_reversal[1 - axis]), 0.002);
                predictions.push(path.iter().map(|s| (pos(s), vel(s))).collect());
                let k = ((t_rev / 0.002).round() as usize).min(path.len() - 1);
                marks.push(((pos(&sw), vel(&sw)), (pos(&path[k]), vel(&path[k])), foot[axis]));
            }
        }
        let all = actual.iter().flatten().chain(predictions.iter().flatten());
        let (x0, x1) = range(all.clone().map(|p| p.0).chain(marks.iter().map(|m| m.2)), 0.05);
        let (v0, v1) = range(all.map(|p| p.1), 0.05);
        let path = dir.join(format!("phase_{name}.png"));
        let root = BitMapBackend::new(&path, (900, 670)).into_drawing_area();
        root.fill(&WHITE)?;
        let (plot, legend) = root.split_vertically(645);
        let mut chart = ChartBuilder::on(&plot)
            .caption(
                format!(
                    "CoM phase portrait, {name}: last {} steps ({} CoM)",
                    actual.len(),
                    trace.source()
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, v0.min(-0.01)..v1.max(0.01))?;
        chart
            .configure_mesh()
            .x_desc(format!("{name} (m)"))
            .y_desc(format!("d{name}/dt (m/s)"))
            .draw()?;
        for (i, pts) in actual.into_iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                .label(format!("step {}", steps[i + 1].step))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        for (i, pts) in predictions.into_iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart.draw_series(LineSeries::new(pts, color.mix(0.5).stroke_width(1)))?;
        }
        for (i, (switch, reversal, foot)) in marks.into_iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart.draw_series(std::iter::once(TriangleMarker::new(switch, 7, color.filled())))?;
            chart.draw_series(std::iter::once(Circle::new(reversal, 5, color.stroke_width(2))))?;
            chart.draw_series(std::iter::once(Cross::new(
                (foot, 0.0),
                8,
                color.stroke_width(2),
            )))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        legend.draw(&Text::new(
            format!("thick: {} CoM; thin: the plan's predicted path after the switch; triangle: predicted switch; circle: planned reversal (t'); cross: planned footstep", trace.source()),
            (20, 5),
            ("sans-serif", 12),
        ))?;
        root.present()?;
    }
    Ok(())
}

fn footsteps(dir: &Path, trace: &Trace) -> Result<()> {
    let planned: Vec<[f64; 3]> = trace.steps.iter().filter_map(|s| s.planned_footstep).collect();
    let landed: Vec<[f64; 3]> = trace.steps.iter().map(|s| s.landed).collect();
    let xs = trace
        .path
        .iter()
        .map(|p| p[0])
        .chain(landed.iter().map(|p| p[0]))
        .chain(trace.goal_path.iter().map(|p| p[0]));
    let ys = trace
        .path
        .iter()
        .map(|p| p[1])
        .chain(landed.iter().map(|p| p[1]))
        .chain(trace.goal_path.iter().map(|p| p[1]));
    let (x0, x1) = range(xs, 0.08);
    let (y0, y1) = range(ys, 0.08);
    // Same scale on both axes.
    let half = 0.5 * (x1 - x0).max(y1 - y0);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let path = dir.join("footsteps.png");
    let root = BitMapBackend::new(&path, (800, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("Footsteps from above ({} steps)", landed.len()), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    chart
        .draw_series(LineSeries::new(trace.path.iter().map(|p| (p[0], p[1])), BLUE.mix(0.5)))?
        .label(format!("CoM ({})", trace.source()))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.mix(0.5)));
    chart
        .draw_series(planned.iter().map(|p| Circle::new((p[0], p[1]), 4, BLACK.stroke_width(1))))?
        .label("planned footstep")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.stroke_width(1)));
    chart
        .draw_series(landed.iter().map(|p| Cross::new((p[0], p[1]), 4, RED.stroke_width(1))))?
        .label(format!("landed ({})", trace.source()))
        .legend(|(x, y)| Cross::new((x + 10, y), 4, RED.stroke_width(1)));
    if !trace.goal_path.is_empty() {
        chart
            .draw_series(LineSeries::new(
                trace.goal_path.iter().map(|p| (p[0], p[1])),
                GREEN.stroke_width(2),
            ))?
            .label("goal")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN.stroke_width(2)));
        // A point goal is a path of one point: mark where the goal ends.
        if let Some(g) = trace.goal_path.last() {
            chart.draw_series(std::iter::once(Circle::new((g[0], g[1]), 6, GREEN.filled())))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

fn height(dir: &Path, trace: &Trace) -> Result<()> {
    let r: Vec<&Sample> = trace.recent.iter().collect();
    let (t0, t1) = (r[0].t, r[r.len() - 1].t);
    let (z0, z1) = range(r.iter().flat_map(|s| [s.com.z, s.height_target]), 0.1);
    let path = dir.join("height.png");
    let root = BitMapBackend::new(&path, (900, 450)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("CoM height against the surface", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, z0..z1)?;
    chart.configure_mesh().x_desc("t (s)").y_desc("z (m)").draw()?;
    chart
        .draw_series(LineSeries::new(
            r.iter().map(|s| (s.t, s.height_target)),
            BLACK.stroke_width(1),
        ))?
        .label("surface h(x, y)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(r.iter().map(|s| (s.t, s.com.z)), BLUE.stroke_width(2)))?
        .label(format!("CoM z ({})", trace.source()))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}

fn torques(dir: &Path, trace: &Trace) -> Result<()> {
    let window = 2.0;
    let t_end = trace.recent.back().map_or(0.0, |s| s.t);
    let r: Vec<&Sample> = trace.recent.iter().filter(|s| s.t >= t_end - window).collect();
    let (t0, t1) = (r[0].t, r[r.len() - 1].t);
    let path = dir.join("torques.png");
    let root = BitMapBackend::new(&path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let names =
        ["right abduction", "right hip", "right knee", "left abduction", "left hip", "left knee"];
    let panels = root.split_evenly((3, 2));
    for (k, area) in panels.iter().enumerate() {
        // Rows: abduction, hip, knee; columns: right, left.
        let j = (k % 2) * 3 + k / 2;
        let (lo, hi) = range(r.iter().flat_map(|s| [s.torque[j], s.spring_torque[j]]), 0.1);
        let mut chart = ChartBuilder::on(area)
            .caption(names[j], ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(25)
            .y_label_area_size(45)
            .build_cartesian_2d(t0..t1, lo..hi)?;
        chart.configure_mesh().y_desc("N·m").draw()?;
        chart
            .draw_series(LineSeries::new(r.iter().map(|s| (s.t, s.torque[j])), BLUE))?
            .label("commanded")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(r.iter().map(|s| (s.t, s.spring_torque[j])), RED))?
            .label("spring")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        if k == 0 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}
