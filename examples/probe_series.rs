//! TEMPORARY probe: one strapdown flight, a line every 300 s.
use ins_health::estimation::coupled::kinematics::enu_from_ned;
use ins_health::evaluate::strapdown::StrapdownScenario;
use ins_health::sim::strapdown::{Event, Simulator};
use ins_health::{Estimator, Event as Ev};

fn main() {
    let a: Vec<f64> = std::env::args().skip(1).filter_map(|x| x.parse().ok()).collect();
    let seed = a.first().copied().unwrap_or(5002.0) as u64;
    let hours = a.get(1).copied().unwrap_or(8.0);
    let every = a.get(2).copied().unwrap_or(300.0);
    let s = StrapdownScenario::reference(hours, seed);
    let sim = Simulator::new(s.sim.clone()).unwrap();
    let mut est = Estimator::new(&s.params);
    let mut last = None;
    let mut next = 0.0;
    let start = s.sim.start_ns;
    for ev in sim {
        if let Event::Truth(t) = &ev {
            let Some(u): Option<&Box<ins_health::estimator::Update>> = last.as_ref() else { continue };
            if u.stamp_ns != t.stamp_ns { continue; }
            let ts = (t.stamp_ns - start) as f64 * 1e-9;
            if ts < next { continue; }
            next += every;
            let phi = enu_from_ned() * t.attitude_error_ned;
            let c = u.coupled.unwrap();
            let id = &u.channels[0].identification;
            println!("{ts:7.0} phiE {:8.3}/{:6.3}/{:6.3} phiN {:8.3}/{:6.3}/{:6.3} phiU {:8.2}/{:7.2}/{:6.2} mrad glr {:7.1} tau {:7.0} sig {:6.3} fh {:5.2}",
                phi.x*1e3, c.state[2]*1e3, c.sigma[2]*1e3, phi.y*1e3, c.state[3]*1e3, c.sigma[3]*1e3, phi.z*1e3, c.state[4]*1e3, c.sigma[4]*1e3,
                u.channels[0].glr, id.tau, id.sigma/4.848e-6, (t.specific_force_ned.x.powi(2)+t.specific_force_ned.y.powi(2)).sqrt());
            continue;
        }
        for input in s.inputs.inputs(&ev) {
            for e in est.push(input) {
                if let Ev::Update(u) = e { last = Some(u); }
            }
        }
    }
}
