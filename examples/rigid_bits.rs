use spheropod::model::Design;
use spheropod::sim::{Model, Scenario};
fn main() {
    let mut out = String::new();
    for (k, (g, cap, steps)) in [(9.81, 60.0, 2000), (1.35, 30.0, 2000), (3.71, 120.0, 600), (1.62, 60.0, 300)].into_iter().enumerate() {
        let s = Scenario::with_steps(g, cap, steps);
        let mut d = Design::centre();
        for j in 0..d.raw.len() {
            d.raw[j] += 0.37 * ((k * 7 + j * 3) as f64).sin();
        }
        let (e, gr) = s.with_model(Model::Rigid).evaluate_with_gradient(&d);
        out += &format!("{:x}", e.loss.to_bits());
        for x in gr.raw {
            out += &format!(" {:x}", x.to_bits());
        }
        out += "\n";
    }
    print!("{out}");
}
