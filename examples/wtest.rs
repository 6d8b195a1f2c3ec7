use glam::Vec3;
use relight::bsdf::Bsdf;
fn main() {
    let mut rng = relight::sampling::rng::Rng::new(3);
    for rough in [0.2f32, 0.5] {
        let b = Bsdf::new(Vec3::new(0.8, 0.1, 0.1), 0.0, rough, 1.0, Vec3::ONE, 1.5);
        for theta in [0f32, 45.0, 75.0, 85.0, 88.0, 89.5] {
            let t = theta.to_radians();
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let mut mx = 0f32;
            let mut sum = 0f64;
            let n = 200000;
            for _ in 0..n {
                if let Some(s) = b.sample(wo, rng.next_f32(), rng.next_vec2()) {
                    let w = (s.f * s.wi.z / s.pdf).max_element();
                    mx = mx.max(w);
                    sum += w as f64;
                }
            }
            println!(
                "rough {rough} θ {theta}: p_spec {:.3} max weight {mx:.3} mean {:.3}",
                b.p_spec(wo.z),
                sum / n as f64
            );
        }
    }
}
