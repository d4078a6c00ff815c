use dynamics::reference::model::nominal_vehicle7;
use dynamics::reference::params::RefParams;
use learn::data::*;
use learn::rollout::*;
use std::time::Instant;

fn main() {
    let set = read_set(std::path::Path::new("runs/traces"), &ColumnMap::default()).unwrap();
    let start = nominal_vehicle7(&RefParams::escort());
    let p = *start.params();
    for t in set.validation.iter().chain(&set.train) {
        let r = rmse(&rollout(&p, t), t);
        let mut t2 = t.clone();
        for (u, a) in t2
            .inputs
            .iter_mut()
            .zip(t.pressure_actual.as_ref().unwrap())
        {
            u.brake_pressure = *a;
        }
        // actual pressures are at t_k; inputs held over [t_k,t_k+1): shift by one
        let r2 = rmse(&rollout(&p, &t2), &t2);
        println!(
            "{:32} yaw {:.3} deg/s (actual-p {:.3})  vx {:.3} vy {:.3} ay {:.3} ws {:.3}",
            t.name,
            r[0].to_degrees(),
            r2[0].to_degrees(),
            r[1],
            r[2],
            r[5],
            r[6]
        );
    }
    let spec = LossSpec {
        weights: [1.0; NOBS],
        spread: spreads(&set.train),
    };
    let free = start.free_indices();
    println!("free {}", free.len());
    let w = Window {
        trace: 2,
        start: 3000,
        len: 200,
    };
    let t0 = Instant::now();
    let n = 5;
    let mut g = None;
    for _ in 0..n {
        g = window_gradient(&p, &free, &set.train[2], &w, &spec);
    }
    let el = t0.elapsed().as_secs_f64() / n as f64;
    println!(
        "grad window 200: {:.3} ms -> {:.2} us/step; loss {:?}",
        el * 1e3,
        el * 1e6 / 200.0,
        g.as_ref().map(|g| g.0)
    );
    let t0 = Instant::now();
    for _ in 0..n {
        let _ = window_loss(&p, &set.train[2], &w, &spec);
    }
    let el = t0.elapsed().as_secs_f64() / n as f64;
    println!("f64 window 200: {:.2} us/step", el * 1e6 / 200.0);
    // FD check of a few
    let (l0, g0) = g.unwrap();
    for (k, &i) in free.iter().enumerate().take(60) {
        let hh = 1e-6 * p.v[i].abs().max(1e-3);
        let mut pp = p;
        pp.v[i] += hh;
        let lp = window_loss(&pp, &set.train[2], &w, &spec).unwrap();
        let mut pm = p;
        pm.v[i] -= hh;
        let lm = window_loss(&pm, &set.train[2], &w, &spec).unwrap();
        let fd = (lp - lm) / (2.0 * hh);
        if (fd - g0[k]).abs() > 1e-4 * (fd.abs() + g0[k].abs()) + 1e-9 {
            println!(
                "  {} ad {:.6e} fd {:.6e}",
                dynamics::PARAM_INFO[i].name,
                g0[k],
                fd
            );
        }
    }
    println!("loss {l0}");
}
