//! Probe (issue 25, part 2): how still the water of a scene is. Runs
//! `scene.toml` for `T` s (default 6) and prints, per 0.5 s, the rms speed
//! (m/s) of the liquid more than 3 cm from the solid's starting box whose
//! latent fraction never changed, its net (mean) velocity, and the cosine
//! between consecutive frames' velocities. `SETTLE=s` sets every liquid
//! block's settle.
use floe::scene::{self, Source};
use floe_core::{Phase, Shape, Vec3};

fn main() {
    let path = std::env::args().nth(1).expect("scene file");
    let t_end: f64 = std::env::var("T")
        .map(|v| v.parse().unwrap())
        .unwrap_or(6.0);
    let src = Source {
        file: path.clone(),
        text: std::fs::read_to_string(&path).unwrap(),
    };
    let mut resolved = src.resolve(16 << 30).unwrap_or_else(|e| panic!("{e}"));
    if let Ok(s) = std::env::var("SETTLE") {
        for b in &mut resolved.setup.liquids {
            b.settle = s.parse().unwrap();
        }
    }
    let (lo, hi) = match &resolved.setup.solids[0].shape {
        Shape::Box { min, max } => (*min, *max),
        _ => panic!("box solid"),
    };
    let start = std::time::Instant::now();
    let mut sim = scene::build(&resolved, &src).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("built (settled) in {:.1} s", start.elapsed().as_secs_f64());
    let n = sim.particles().len();
    let mut changed = vec![false; n];
    let mut prev: Vec<Vec3> = vec![Vec3::ZERO; n];
    let frame = 1.0 / 30.0;
    let mut t = 0.0;
    let (mut sum2, mut cnt, mut net, mut cos_sum, mut cos_n) =
        (0.0f64, 0usize, Vec3::ZERO, 0.0f64, 0usize);
    let mut k = 0;
    loop {
        let p = sim.particles();
        let mut v_now = vec![Vec3::ZERO; n];
        for i in 0..p.len() {
            let id = p.id[i] as usize;
            if p.latent_fraction[i] != 1.0 || p.phase[i] != Phase::Liquid {
                changed[id] = true;
            }
            v_now[id] = p.v[i];
        }
        for i in 0..p.len() {
            let id = p.id[i] as usize;
            let x = p.x[i];
            let d = (x - x.clamp(lo, hi)).length();
            if changed[id] || d < 0.03 {
                continue;
            }
            sum2 += p.v[i].length_squared() as f64;
            cnt += 1;
            net += p.v[i];
            let (a, b) = (prev[id], p.v[i]);
            if a.length() > 1e-6 && b.length() > 1e-6 {
                cos_sum += (a.dot(b) / (a.length() * b.length())) as f64;
                cos_n += 1;
            }
        }
        prev = v_now;
        if std::env::var_os("PERFRAME").is_some() {
            let solid = p.phase.iter().filter(|&&ph| ph == Phase::Solid).count();
            let (mut s2, mut c) = (0.0f64, 0usize);
            for i in 0..p.len() {
                let x = p.x[i];
                if !changed[p.id[i] as usize] && (x - x.clamp(lo, hi)).length() >= 0.03 {
                    s2 += p.v[i].length_squared() as f64;
                    c += 1;
                }
            }
            println!(
                "  frame {k} solid {solid} far rms {:.4}",
                (s2 / c.max(1) as f64).sqrt()
            );
        }
        if k % 15 == 0 {
            let (mut s2, mut sn, mut n2, mut nn) = (0.0f64, 0usize, 0.0f64, 0usize);
            for i in 0..p.len() {
                let x = p.x[i];
                let d = (x - x.clamp(lo, hi)).length();
                if p.phase[i] == Phase::Solid && !p.pinned[i] {
                    s2 += p.v[i].length_squared() as f64;
                    sn += 1;
                } else if p.phase[i] == Phase::Liquid && d < 0.03 {
                    n2 += p.v[i].length_squared() as f64;
                    nn += 1;
                }
            }
            println!(
                "   free solid: {sn} rms {:.4}; liquid near cube: {nn} rms {:.4}",
                (s2 / sn.max(1) as f64).sqrt(),
                (n2 / nn.max(1) as f64).sqrt()
            );
            println!(
                "t {t:.2}: rms {:.4} m/s, net {:.4} m/s, cos {:.2}, {} particles",
                (sum2 / cnt.max(1) as f64).sqrt(),
                net.length() / cnt.max(1) as f32,
                cos_sum / cos_n.max(1) as f64,
                cnt / if k == 0 { 1 } else { 15 }
            );
            (sum2, cnt, net, cos_sum, cos_n) = (0.0, 0, Vec3::ZERO, 0.0, 0);
        }
        if t >= t_end - 1e-9 {
            break;
        }
        sim.advance(frame).unwrap();
        t += frame;
        k += 1;
    }
    eprintln!("total {:.1} s", start.elapsed().as_secs_f64());
}
