use ins_health::evaluate::{Scenario, monte_carlo};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let hours: f64 = a.get(1).and_then(|a| a.parse().ok()).unwrap_or(8.0);
    let first: u64 = a.get(2).and_then(|a| a.parse().ok()).unwrap_or(101);
    let n: usize = a.get(3).and_then(|a| a.parse().ok()).unwrap_or(22);
    let tol: f64 = a.get(4).and_then(|a| a.parse().ok()).unwrap_or(1e-9);
    let runs = monte_carlo(
        |seed| {
            let mut s = Scenario::matched(hours, seed);
            s.params.gain_freeze_tolerance = tol;
            s
        },
        first,
        n,
    );
    for r in &runs {
        for (k, c) in r.channels.iter().enumerate() {
            if c.glr_max > 9.0 {
                println!(
                    "seed {} ch {} glr_max {:.2} at {:.0} s",
                    r.seed, k, c.glr_max, c.glr_max_at
                );
            }
        }
    }
}
