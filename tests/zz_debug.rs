use cpsbench::plant::rapier::RapierPlant;
use cpsbench::plant::{Dynamics, spec};
#[test]
fn dbg() {
    let spec = spec::resolve("acrobot").unwrap();
    let mut r = RapierPlant::build(&spec).unwrap();
    let mut s = [0.0; 4];
    r.state(&mut s);
    println!("{s:?}");
    Dynamics::set_state(&mut r, &[0.05, 0.02, 0.01, 0.0]);
    r.state(&mut s);
    println!("{s:?}");
    for _ in 0..3 {
        Dynamics::step(&mut r, &[0.0]);
        r.state(&mut s);
        println!("{s:?}");
    }
}
