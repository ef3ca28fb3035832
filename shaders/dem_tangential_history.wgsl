// Mindlin tangential spring with history and a Coulomb cap (src/contact/tangential_history.rs; LIGGGHTS
// tangential_model_history). The history is first turned into the current tangent plane keeping its
// length (src/contact/mod.rs turn_into_tangent_plane), then xi += v_t dt, F_t = -S_t xi - gamma_t v_t; past
// mu |F_n| the contact slides and xi is reset to match the capped force.
// whether the last tangential_force hit the Coulomb cap (gross sliding)
var<private> slid: bool;

fn tangential_force(xi: ptr<function, vec3<f32>>, n: vec3<f32>, v_t: vec3<f32>, s_t: f32, gamma_t: f32, cap: f32, dt: f32) -> vec3<f32> {
    var x = *xi;
    let normal_part = dot(x, n);
    let len2 = dot(x, x);
    if (normal_part != 0.0) {
        let tp = x - n * normal_part;
        let new_len2 = dot(tp, tp);
        // 1/sqrt(1 - u), u = normal_part^2 / len2, by its series for the usual small turn (exact to
        // (5/16) u^3, below f32's precision for u < 1e-3)
        let np2 = normal_part * normal_part;
        if (np2 < 1e-3 * len2) {
            let u = np2 / len2;
            x = tp * (1.0 + u * (0.5 + 0.375 * u));
        } else if (new_len2 > 0.0) {
            x = tp * sqrt(len2 / new_len2);
        } else {
            x = tp;
        }
    }
    x += v_t * dt;
    let spring = x * -s_t;
    let spring2 = dot(spring, spring);
    if (spring2 > cap * cap) {
        let f = spring * (cap / sqrt(spring2));
        *xi = f * (-1.0 / s_t);
        slid = true;
        return f;
    }
    *xi = x;
    return spring - v_t * gamma_t;
}
