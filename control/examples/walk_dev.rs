//! Development harness: bridge (lockstep) + control stack + planner in one loop.
use std::sync::Arc;

use pointfoot_bridge::wire::{HarnessAction, HarnessCommand};
use pointfoot_bridge::{Bridge, BridgeConfig};
use pointfoot_control::walking::{Event, GaitParams, HarnessRequest, ModeCommand};
use pointfoot_control::wbosc::{WboscController, WboscParams};
use pointfoot_control::{ControlStack, JointCommand, Measurement};
use pointfoot_model::config::Robot;
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::surface::Flat;
use pointfoot_plugins::{HeightSurface, PLANNERS};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let verbose = std::env::var("V").is_ok();
    let verbose_plan = std::env::var("VP").is_ok();
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml");
    let robot = Robot::load(root).unwrap();
    let mut cfg = BridgeConfig::default();
    cfg.sensors.noise = std::env::var("NOISE").map(|v| v != "0").unwrap_or(true);
    cfg.actuators.ideal = std::env::var("IDEAL").is_ok();
    cfg.sensors.seed = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    if let Ok(t) = std::env::var("RELEASE") {
        cfg.harness.release_time = t.parse().unwrap();
    }
    let mut bridge = Bridge::new(robot.clone(), &cfg).unwrap();
    let z0: f64 = std::env::var("Z0").ok().and_then(|s| s.parse().ok()).unwrap_or(0.85);
    let surface: Arc<dyn HeightSurface> = Arc::new(Flat { z0 });
    let terrain = Flat { z0: 0.0 };
    let mut wp = WboscParams::default();
    if let Ok(f) = std::env::var("FOOT_HZ") {
        wp.foot_frequency = f.parse().unwrap();
        wp.foot_damping_ratio = 1.0;
    }
    if std::env::var("NOBAL").is_ok() {
        wp.balance_friction = false;
    }
    let mut gait = GaitParams::default();
    if let Ok(t) = std::env::var("WAIT") {
        gait.release = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("TX") {
        gait.t_reversal[0] = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("TY") {
        gait.t_reversal[1] = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("STEPY") {
        gait.step_y[1] = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("MINW") {
        gait.step_y[0] = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("WIDTH_BIAS") {
        gait.width_bias = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("LIFT") {
        gait.lift = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("LAND") {
        gait.land = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("DS") {
        gait.dual_support = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("DEPTH") {
        gait.landing_depth = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("REPLAN") {
        gait.replan_period = t.parse().unwrap();
    }
    if let Ok(t) = std::env::var("REPLAN_UNTIL") {
        gait.replan_until = t.parse().unwrap();
    }
    let mut stack = ControlStack::new(
        robot.clone(),
        Box::new(WboscController::new(wp)),
        gait,
        surface.clone(),
        Arc::new(Flat { z0: 0.0 }),
    )
    .unwrap();
    let mut pp = serde_json::json!({});
    if let Ok(g) = std::env::var("GOAL_GAIN") {
        pp["goal_gain"] = g.parse::<f64>().unwrap().into();
    }
    if let Ok(g) = std::env::var("GOAL_SAT") {
        let v: Vec<f64> = g.split(',').map(|x| x.parse().unwrap()).collect();
        pp["goal_saturation"] = serde_json::json!(v);
    }
    let planner = PLANNERS.build(&PluginSpec::with_params("newton", pp)).unwrap();
    let n = robot.config.actuators.len();
    let legs = [0usize, 0, 0, 1, 1, 1];
    let mut m = Measurement::zeros(n);
    let mut cmd = JointCommand::zeros(n);
    let mut wire = pointfoot_bridge::wire::CommandMsg {
        version: 1,
        seq: 0,
        state_seq: 0,
        joints: vec![Default::default(); n],
    };
    let ticks = (seconds / 0.001) as u64;
    use std::io::Write;
    let mut trace = std::env::var("TRACE")
        .ok()
        .map(|p| std::io::BufWriter::new(std::fs::File::create(p).unwrap()));
    if let Some(w) = trace.as_mut() {
        writeln!(w, "t,phase,cx,cy,cz,vx,vy,vz,tx,ty,tz,tvx,tvy,rx,ry,rz,lx,ly,lz,cr,cl,zref,fx,fy,fz,trx,try_,tlx,tly,nr,nl,t0,t1,t2,t3,t4,t5").unwrap();
    }
    let mut err_p: f64 = 0.0;
    let mut err_v: f64 = 0.0;
    let mut count: f64 = 0.0;
    for tick in 0..ticks {
        wire.seq = tick + 1;
        for k in 0..n {
            wire.joints[k].tau = cmd.torque[k];
            wire.joints[k].schedule = match cmd.schedule[legs[k]] {
                pointfoot_control::GainSchedule::Stance => {
                    pointfoot_bridge::wire::GainSchedule::Stance
                }
                pointfoot_control::GainSchedule::Swing => {
                    pointfoot_bridge::wire::GainSchedule::Swing
                }
            };
        }
        bridge.submit(&wire).unwrap();
        let state = bridge.advance().unwrap().clone();
        m.time = state.t;
        m.joint_position.copy_from_slice(&state.joint_position);
        m.joint_velocity.copy_from_slice(&state.joint_velocity);
        m.imu_orientation = state.imu.orientation;
        m.imu_angular_velocity = state.imu.angular_velocity;
        m.foot_contact = state.contact;
        if tick == 2500 {
            stack.machine_mut().command(ModeCommand::Start).unwrap();
        }
        if let Err(e) = stack.tick(&m, &mut cmd) {
            println!("t={:.3} controller error {e}", state.t);
            break;
        }
        while let Some(h) = stack.machine_mut().take_harness_request() {
            let a = match h {
                HarnessRequest::Lower => HarnessAction::Lower,
                HarnessRequest::Freeze => HarnessAction::Freeze,
                HarnessRequest::Release => HarnessAction::Release,
                HarnessRequest::HoldHere => HarnessAction::HoldHere,
                HarnessRequest::Raise => HarnessAction::Raise,
            };
            bridge.harness(HarnessCommand::Action(a));
        }
        if let Some(mut ticket) = stack.machine_mut().take_plan_request() {
            if let Ok(g) = std::env::var("GOAL") {
                let v: Vec<f64> = g.split(',').map(|x| x.parse().unwrap()).collect();
                ticket.request.goal = Some([v[0], v[1]]);
            }
            if let Ok(g) = std::env::var("GOALV") {
                // A point moving at this speed along x from the start of walking (t = 5 s).
                let v: f64 = g.parse().unwrap();
                ticket.request.goal = Some([v * (ticket.time - 5.0).max(0.0), 0.0]);
            }
            let plan = planner.plan(&ticket.request, surface.as_ref(), &terrain).unwrap();
            if verbose_plan {
                println!("REQ t={:.3} {:?} -> {:?}", ticket.time, ticket.request, plan);
            }
            stack.machine_mut().deliver_plan(ticket.id, plan, false);
        }
        let truth = bridge.ground_truth().clone();
        let e = stack.estimate().clone();
        if stack.machine().phase().is_walking() {
            let dp = (e.com - nalgebra::Vector3::from(truth.com)).norm();
            let dv = (e.com_velocity - nalgebra::Vector3::from(truth.com_velocity)).norm();
            err_p += dp * dp;
            err_v += dv * dv;
            count += 1.0;
        }
        while let Some(ev) = stack.machine_mut().take_event() {
            match ev {
                Event::Touchdown { .. } | Event::Fall { .. } | Event::Plan { .. } => {
                    println!("{}", serde_json::to_string(&ev).unwrap())
                }
                _ if verbose => println!("{}", serde_json::to_string(&ev).unwrap()),
                _ => {}
            }
        }
        if verbose && tick % 50 == 0 {
            let r = stack.reference();
            println!(
                "t={:.3} ph={:?} com=({:.3},{:.3},{:.3}) v=({:.3},{:.3},{:.3}) truth_com=({:.3},{:.3},{:.3}) zref={:.3} feet r=({:.3},{:.3},{:.3}) l=({:.3},{:.3},{:.3}) c={:?} tau={:?} hf={:?}",
                state.t,
                stack.machine().phase(),
                e.com.x,
                e.com.y,
                e.com.z,
                e.com_velocity.x,
                e.com_velocity.y,
                e.com_velocity.z,
                truth.com[0],
                truth.com[1],
                truth.com[2],
                r.com_height.position,
                e.feet[0].x,
                e.feet[0].y,
                e.feet[0].z,
                e.feet[1].x,
                e.feet[1].y,
                e.feet[1].z,
                e.contact,
                cmd.torque.iter().map(|x| (x * 10.0).round() / 10.0).collect::<Vec<_>>(),
                truth.harness_force
            );
            let f = &truth.feet;
            println!(
                "     truth feet r=({:.3},{:.3}) N={:.0} F=({:.0},{:.0}) slip={:.3}  l=({:.3},{:.3}) N={:.0} F=({:.0},{:.0}) slip={:.3}",
                f[0].position[0],
                f[0].position[1],
                f[0].normal_force,
                f[0].force[0],
                f[0].force[1],
                f[0].slip_distance,
                f[1].position[0],
                f[1].position[1],
                f[1].normal_force,
                f[1].force[0],
                f[1].force[1],
                f[1].slip_distance
            );
        }
        if let Some(w) = trace.as_mut() {
            let r = stack.reference();
            let f = &truth.feet;
            let ph = stack.machine().phase() as u8;
            writeln!(w, "{:.4},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.1},{:.1},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2}",
                state.t, ph, e.com.x, e.com.y, e.com.z, e.com_velocity.x, e.com_velocity.y, e.com_velocity.z,
                truth.com[0], truth.com[1], truth.com[2], truth.com_velocity[0], truth.com_velocity[1],
                e.feet[0].x, e.feet[0].y, e.feet[0].z, e.feet[1].x, e.feet[1].y, e.feet[1].z,
                e.contact[0] as u8, e.contact[1] as u8, r.com_height.position,
                r.free_foot.position.x, r.free_foot.position.y, r.free_foot.position.z,
                f[0].position[0], f[0].position[1], f[1].position[0], f[1].position[1], f[0].normal_force, f[1].normal_force,
                cmd.torque[0], cmd.torque[1], cmd.torque[2], cmd.torque[3], cmd.torque[4], cmd.torque[5]).unwrap();
        }
        if truth.fallen {
            println!("t={:.3} caught by the rope", state.t);
            break;
        }
    }
    let e = stack.estimate();
    println!(
        "SUMMARY seed {} steps {} phase {:?} est rms p {:.4} v {:.4} final com ({:.3},{:.3}) t {:.1}",
        cfg.sensors.seed,
        stack.machine().steps(),
        stack.machine().phase(),
        (err_p / count.max(1.0)).sqrt(),
        (err_v / count.max(1.0)).sqrt(),
        e.com.x,
        e.com.y,
        e.time
    );
}
