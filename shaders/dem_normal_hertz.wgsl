// Hertz normal contact (src/contact/normal_hertz.rs; Hertz 1882, LIGGGHTS normal_model_hertz):
// S_n = 2 E* sqrt(R* overlap), F_n = 2/3 S_n overlap. Returns (elastic force [N], S_n [N/m]).
fn normal_elastic(pp: Pair, overlap: f32, r_eff: f32) -> vec2<f32> {
    let s_n = 2.0 * pp.a.x * sqrt(r_eff * overlap);
    return vec2<f32>(2.0 / 3.0 * s_n * overlap, s_n);
}
