//! The control loop under random schedules of every simulated fault, and the simulator's own
//! stalls: the head stays safe and the outcome is always clear.

mod support;
use nod_sim::server::{Options, Server};
use nod_sim::table::addr;
use nod_sim::world::World;
use support::head::{assert_ends_at_neutral, assert_safe, open, robot, with_fault};

/// A random fault schedule: wire faults at random rates, and up to two servo or port events.
fn chaos_spec(seed: u64) -> String {
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{Rng, SeedableRng};
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = || f64::from(rng.next_u32()) / f64::from(u32::MAX);
    let mut items = vec![
        format!("seed={seed}"),
        format!("drop={:.3}", 0.05 * unit()),
        format!("crc={:.3}", 0.05 * unit()),
        format!("garbage={:.3}", 0.1 * unit()),
        format!("late={:.3}:{:.0}", 0.02 * unit(), 80.0 * unit()),
    ];
    let events = (unit() * 3.0) as usize;
    for _ in 0..events {
        let t = 0.2 + 2.5 * unit();
        let id = 1 + (unit() * 2.99) as u8;
        items.push(match (unit() * 4.0) as u8 {
            0 => format!("vanish={id}@{t:.2}"),
            1 => format!("overload={id}@{t:.2}"),
            2 => format!("overheat={id}@{t:.2}"),
            _ => format!("port-gone@{t:.2}"),
        });
    }
    items.join(",")
}

#[test]
fn under_any_schedule_of_faults_the_head_stays_safe_and_the_outcome_is_clear() {
    let robot = robot();
    let dt = 1.0 / f64::from(robot.shaper.control_rate_hz);
    let (mut clean, mut faulted) = (0, 0);
    for seed in 0..24 {
        let spec = chaos_spec(seed);
        let (r, _server) = with_fault(&spec);
        let s = match &r {
            Ok(s) => s,
            Err(e) => &e.summary,
        };
        assert_safe(&robot, s);
        // Never a step over the acceleration limit either (the shaper's, plus rounding).
        let v: Vec<[f64; 3]> = std::iter::once(s.start_present_deg)
            .chain(s.setpoints_deg.iter().copied())
            .collect::<Vec<_>>()
            .windows(2)
            .map(|w| std::array::from_fn(|i| (w[1][i] - w[0][i]) / dt))
            .collect();
        for (k, pair) in v.windows(2).enumerate() {
            for (i, j) in robot.shaper.joints.iter().enumerate() {
                let a = (pair[1][i] - pair[0][i]) / dt;
                let allowed = f64::from(j.max_acceleration.0) * 1.01 + 10.0;
                assert!(
                    a.abs() <= allowed,
                    "{spec}: setpoint {k} axis {i}: {a} °/s²"
                );
            }
        }
        match r {
            Ok(s) => {
                clean += 1;
                assert_ends_at_neutral(&robot, &s, &[0, 1, 2]);
            }
            Err(e) => {
                faulted += 1;
                let msg = e.error.to_string();
                match e.joint {
                    Some(i) => {
                        let id = robot.shaper.joints[i].id;
                        let axis = nod_core::Axis::ALL[i].name();
                        assert!(
                            msg.contains(&format!("servo {id} ({axis})")),
                            "{spec}: {msg}"
                        );
                        let healthy: Vec<usize> = (0..3).filter(|&h| h != i).collect();
                        assert_ends_at_neutral(&robot, &e.summary, &healthy);
                    }
                    None => assert!(
                        msg.contains("serial port went away"),
                        "{spec}: a fault of no joint is the port: {msg}"
                    ),
                }
            }
        }
    }
    assert!(
        clean > 0 && faulted > 0,
        "{clean} clean, {faulted} faulted runs"
    );
}

#[test]
fn nod_speak_under_random_faults_finishes_or_names_what_failed() {
    for seed in [100, 101, 102, 103, 104, 105] {
        let spec = chaos_spec(seed);
        let out = support::nod(&["speak", "--sim", "--lockstep", "--fault", &spec]);
        let err = String::from_utf8_lossy(&out.stderr);
        match out.status.code() {
            Some(0) => assert!(err.contains("simulated head:"), "{spec}: {err}"),
            Some(1) => assert!(
                err.contains("nod: error: servo ") || err.contains("serial port went away"),
                "{spec}: {err}"
            ),
            other => panic!("{spec}: exit {other:?}: {err}"),
        }
    }
}

#[test]
fn a_stall_of_the_simulator_itself_is_not_blamed_on_the_host() {
    let robot = robot();
    let server = Server::start(
        World::new(robot.shaper.joints).expect("head"),
        Options::default(), // real time
    )
    .expect("simulator");
    let mut servos = open(&robot, &server);
    servos.check_ready().expect("ready");
    let ids = robot.shaper.joints.map(|j| j.id);
    let (present, _) = servos.present().expect("present");
    for &id in &ids {
        servos
            .write(id, addr::BUS_WATCHDOG, &[5]) // 100 ms
            .expect("arm the watchdog");
    }
    servos.write_goals(present, [true; 3]).expect("goals");
    servos.set_torque(&ids, true).expect("torque on");
    std::thread::scope(|scope| {
        // The host keeps writing goals every 10 ms (Sync Write: no reply to wait for) …
        let host = scope.spawn(|| {
            for _ in 0..60 {
                servos.write_goals(present, [true; 3]).expect("goals");
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        });
        // … while the simulator's thread cannot run for 250 ms (its world is held).
        std::thread::sleep(std::time::Duration::from_millis(150));
        let world = server.world();
        std::thread::sleep(std::time::Duration::from_millis(250));
        drop(world);
        host.join().expect("host");
    });
    for &id in &ids {
        let wd = servos.read_value(id, addr::BUS_WATCHDOG, 1).expect("read");
        assert_eq!(
            wd, 5,
            "servo {id}: the host was never silent, the watchdog must hold"
        );
    }
}
