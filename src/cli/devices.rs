//! `cpsbench devices [DEVICE]`.

use clap::Args;

use cpsbench::policy::quantum::{Device, GateNoise, builtin_devices, resolve_device};

/// Flags of `cpsbench devices`.
#[derive(Debug, Args)]
#[command(after_help = "\
A device model is a TOML file with `name`, `description` and exactly one of two tables:
  [calibration]  published figures: one_qubit_gate_error and two_qubit_gate_error (average gate
                 infidelities from randomized benchmarking), readout_error, optional t1_us, t2_us,
                 gate_time_1q_ns, gate_time_2q_ns, and source, date; the simulator's rates are
                 derived from them (thermal relaxation from T1/T2, depolarizing for the rest);
  [noise]        the rates themselves: p1, p2, gamma, lambda, readout (and optional T1/T2 fields).
The built-in models live in assets/devices/ and cite their sources in their headers.")]
pub struct DevicesArgs {
    /// A built-in device name, or the path of a device .toml file, whose calibration, derived
    /// noise model and source to print; omit to list the built-in devices.
    #[arg(value_name = "NAME|FILE")]
    pub device: Option<String>,
}

/// Lists the built-in devices with their noise models, or prints one device.
pub fn run(a: DevicesArgs) -> anyhow::Result<()> {
    match a.device {
        None => {
            let devices = builtin_devices();
            let width = devices.iter().map(|d| d.name.len()).max().unwrap_or(0);
            for d in &devices {
                println!("{:width$}  {}", d.name, d.description);
                println!("{:width$}  {}", "", d.noise);
            }
            println!(
                "\n`cpsbench devices NAME` prints a device's published calibration, how its rates are derived, and its source;\n`cpsbench devices FILE.toml` checks a device file of your own."
            );
        }
        Some(name) => print!("{}", describe(&resolve_device(&name)?)),
    }
    Ok(())
}

/// The full text printed for one device.
fn describe(d: &Device) -> String {
    let mut s = format!("{} — {}\nfile: {}\n", d.name, d.description, d.origin);
    let n = &d.noise;
    match &d.calibration {
        Some(c) => {
            s += &format!("\npublished calibration ({}):\n", c.date);
            s += &format!(
                "  one-qubit gate error (RB average infidelity)  {:e}\n",
                c.one_qubit_gate_error
            );
            s += &format!(
                "  two-qubit gate error (RB average infidelity)  {:e}\n",
                c.two_qubit_gate_error
            );
            s += &format!(
                "  readout error                                 {:e}\n",
                c.readout_error
            );
            if let (Some(t1), Some(t2)) = (c.t1_us, c.t2_us) {
                s += &format!("  T1, T2                                        {t1} µs, {t2} µs\n");
            }
            if let (Some(g1), Some(g2)) = (c.gate_time_1q_ns, c.gate_time_2q_ns) {
                s += &format!("  gate time one-qubit, two-qubit                {g1} ns, {g2} ns\n");
            }
            s += &format!("source: {}\n", c.source);
            s += "\nnoise model derived by GateNoise::from_calibration (thermal relaxation from T1/T2 and\ngate times, depolarizing for the rest of each published error, readout as a bit flip):\n";
        }
        None => s += "\nnoise model given directly in the file's [noise] table:\n",
    }
    s += &format!("  {n}\n");
    let relax_only = GateNoise {
        p1: 0.0,
        p2: 0.0,
        gamma: 0.0,
        lambda: 0.0,
        ..*n
    };
    s += &format!(
        "simulated average gate infidelity: one-qubit {:.4e}, two-qubit {:.4e}",
        n.average_gate_infidelity_1q(),
        n.average_gate_infidelity_2q()
    );
    if n.t1_us.is_some() {
        s += &format!(
            "\n  of which thermal relaxation:     one-qubit {:.4e}, two-qubit {:.4e}",
            relax_only.average_gate_infidelity_1q(),
            relax_only.average_gate_infidelity_2q()
        );
    }
    s += "\n";
    if let Some(c) = &d.calibration {
        for (what, p, published) in [
            ("p1", n.p1, c.one_qubit_gate_error),
            ("p2", n.p2, c.two_qubit_gate_error),
        ] {
            if p == 0.0 && published > 0.0 {
                s += &format!(
                    "note: thermal relaxation alone exceeds the published error; {what} is clamped to 0\n"
                );
            }
        }
    }
    s
}
