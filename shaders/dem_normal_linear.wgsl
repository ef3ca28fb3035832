// Linear spring (src/contact/normal_linear.rs): F_n = k overlap, S_n = k (the pair table's b.y).
fn normal_elastic(pp: Pair, overlap: f32, r_eff: f32) -> vec2<f32> {
    return vec2<f32>(pp.b.y * overlap, pp.b.y);
}
