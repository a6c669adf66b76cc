//! A matrix file is refused when it is read, naming the file, the field and
//! the value, if an axis lists a value twice (two conflicting result rows, or
//! two cells under one name) or if any table or key is unknown (a typo that
//! would otherwise be ignored, silently running another study).

mod common;
use common::*;

/// A valid matrix with every axis kind; `{}` placeholders are filled by the cases.
fn matrix_text(matrix_extra: &str, tail: &str) -> String {
    format!(
        "[matrix]\nname = \"checks\"\nplants = [\"cartpole\"]\nseeds = [0, 1]\neval_noise = [0.0, 0.05]\neval_episodes = 2\n{matrix_extra}\n\n[[agents]]\nname = \"m\"\nagent = \"classical\"\nhidden = 4\nepisodes = 2\n\n{tail}"
    )
}

/// Each case must fail at load with exit code 1, naming the file and
/// containing every `want`; nothing is computed.
fn refused(cases: &[(&str, String, &[&str])]) {
    let d = tmpdir();
    for (name, text, wants) in cases {
        let f = d.path().join(format!("{name}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = d.path().join(format!("out-{name}"));
        let o = matrix_cmd(&f, &out, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {e}");
        assert!(
            e.contains(&format!("{name}.toml")),
            "{name}: no file named:\n{e}"
        );
        for w in *wants {
            assert!(e.contains(w), "{name}: wanted `{w}` in:\n{e}");
        }
        assert!(!e.contains("panicked"), "{name}: {e}");
        assert!(!out.join("cells").exists(), "{name}: nothing is computed");
    }
}

#[test]
fn a_value_listed_twice_on_any_axis_is_refused() {
    let m = |extra: &str| matrix_text(extra, "");
    let sweep = |values: &str| {
        matrix_text(
            "",
            &format!(
                "[[sweeps]]\nname = \"pm\"\nparam = \"bodies.pole.mass\"\nvalues = {values}\n"
            ),
        )
    };
    let base = matrix_text("", "");
    let challenge = |name: &str| {
        format!(
            "[[challenges]]\nname = \"{name}\"\nfaults = [{{ kind = \"sensor-bias\", obs = \"theta\", value = 0.05 }}]\n"
        )
    };
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "eval_noise",
            base.replace("eval_noise = [0.0, 0.05]", "eval_noise = [0.0, 0.0]"),
            &["`matrix.eval_noise` lists σ = 0.0 twice", "entries 1 and 2"],
        ),
        (
            "eval_noise_spelt_apart",
            base.replace("eval_noise = [0.0, 0.05]", "eval_noise = [0.05, 0.1, 0.10]"),
            &["`matrix.eval_noise` lists σ = 0.1 twice", "entries 2 and 3"],
        ),
        (
            "eval_noise_signed_zero",
            base.replace("eval_noise = [0.0, 0.05]", "eval_noise = [0.0, -0.0]"),
            &["`matrix.eval_noise` lists σ = 0.0 twice"],
        ),
        (
            "train_noise",
            m("train_noise = [0.1, 0.0, 0.1]"),
            &[
                "`matrix.train_noise` lists σ = 0.1 twice",
                "entries 1 and 3",
            ],
        ),
        (
            "seeds",
            base.replace("seeds = [0, 1]", "seeds = [0, 1, 0]"),
            &["`matrix.seeds` lists 0 twice"],
        ),
        (
            "plants",
            base.replace(
                "plants = [\"cartpole\"]",
                "plants = [\"cartpole\", \"pendulum\", \"cartpole\"]",
            ),
            &["`matrix.plants` lists `cartpole` twice", "entries 1 and 3"],
        ),
        (
            "plants_by_path",
            base.replace(
                "plants = [\"cartpole\"]",
                &format!(
                    "plants = [\"cartpole\", {:?}]",
                    manifest("envs/cartpole.toml").display().to_string()
                ),
            ),
            &["`matrix.plants`", "are both the plant `cartpole`"],
        ),
        (
            "agents",
            m("agents = [\"mlp-64\", \"vqc-paper\", \"mlp-64\"]"),
            &["`matrix.agents` lists `mlp-64` twice", "entries 1 and 3"],
        ),
        (
            "agents_table_and_list",
            m("agents = [\"m\"]"),
            &["agent `m` is declared twice", "`agents[0]`"],
        ),
        (
            "levels",
            m("levels = [\"none\", \"easy\", \"easy\"]"),
            &["`matrix.levels` lists `easy` twice"],
        ),
        (
            "sweep_values",
            sweep("[0.1, 0.2, 0.1]"),
            &[
                "`sweeps[0].values` (`pm`) lists 0.1 twice",
                "entries 1 and 3",
            ],
        ),
        (
            "sweep_names",
            matrix_text(
                "",
                "[[sweeps]]\nname = \"pm\"\nparam = \"bodies.pole.mass\"\nvalues = [0.1]\n\n[[sweeps]]\nname = \"pm\"\nparam = \"bodies.cart.mass\"\nvalues = [0.5]\n",
            ),
            &["`sweeps[0]` and `sweeps[1]` are both named `pm`"],
        ),
        (
            "sweep_plants",
            matrix_text(
                "",
                "[[sweeps]]\nname = \"pm\"\nplants = [\"cartpole\", \"cartpole\"]\nparam = \"bodies.pole.mass\"\nvalues = [0.1]\n",
            ),
            &["`sweeps[0].plants` (`pm`) lists `cartpole` twice"],
        ),
        (
            "challenge_plants",
            matrix_text(
                "",
                "[[challenges]]\nname = \"x\"\nplants = [\"cartpole\", \"cartpole\"]\nfaults = []\n",
            ),
            &["`challenges[0].plants` lists \"cartpole\" twice"],
        ),
        (
            "challenge_names",
            matrix_text("", &(challenge("tb") + "\n" + &challenge("tb"))),
            &["`challenges[0]` and `challenges[1]` are both named `tb`"],
        ),
        (
            "level_and_challenge",
            matrix_text("levels = [\"easy\"]", &challenge("easy")),
            &["challenge `easy` is listed twice"],
        ),
        (
            "gate_noise_devices",
            m("eval_gate_noise = [\"noiseless\", \"ibm_fez\", \"ibm_fez\"]"),
            &[
                "`matrix.eval_gate_noise` lists \"ibm_fez\" twice",
                "entries 2 and 3",
            ],
        ),
        (
            "gate_noise_rates",
            m("eval_gate_noise = [{p2 = 0.01}, {p2 = 0.01}]"),
            &["`matrix.eval_gate_noise` lists", "p2 = 0.01", "twice"],
        ),
        (
            "gate_noise_labels",
            m("eval_gate_noise = [{name = \"a\", p2 = 0.01}, {name = \"a\", p2 = 0.02}]"),
            &[
                "`matrix.eval_gate_noise[1]`",
                "the label `a` is listed twice",
            ],
        ),
    ];
    refused(&cases);
}

#[test]
fn unknown_tables_and_keys_anywhere_are_refused() {
    let m = |extra: &str, tail: &str| matrix_text(extra, tail);
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "matrix_key",
            m("eval_episode = 3", ""),
            &["unknown field `eval_episode`"],
        ),
        (
            "matrix_subtable",
            m("[matrix.options]\nfast = true", ""),
            &["unknown field `options`"],
        ),
        (
            "top_table",
            m("", "[report]\nformat = \"md\"\n"),
            &["unknown field `report`"],
        ),
        (
            "agent_key",
            m(
                "",
                "[[agents]]\nname = \"n\"\nagent = \"classical\"\nhiden = 8\n",
            ),
            &["unknown option `hiden`", "agents.n"],
        ),
        (
            "agent_nested_table",
            m(
                "",
                "[[agents]]\nname = \"q\"\npreset = \"vqc-paper\"\n[agents.gate_noise]\np2 = 0.01\np9 = 0.1\n",
            ),
            &["p9"],
        ),
        (
            "controller_key",
            m(
                "",
                "[[agents]]\nname = \"c\"\ncontroller = \"lqr\"\ngain = 2.0\n",
            ),
            &["`gain` does not apply"],
        ),
        (
            "onnx_key",
            m(
                "",
                &format!(
                    "[[agents]]\nname = \"o\"\nonnx = {:?}\nepisodes = 3\n",
                    manifest("examples/python/cartpole_reinforce.onnx")
                        .display()
                        .to_string()
                ),
            ),
            &["`episodes` does not apply"],
        ),
        (
            "sweep_key",
            m(
                "",
                "[[sweeps]]\nname = \"pm\"\nparam = \"bodies.pole.mass\"\nvalues = [0.1]\nstep = 0.1\n",
            ),
            &["unknown field `step`"],
        ),
        (
            "challenge_key",
            m("", "[[challenges]]\nname = \"x\"\nfautls = []\n"),
            &["`challenges[0]` (`x`)", "unknown field `fautls`"],
        ),
        (
            "challenge_fault_key",
            m(
                "",
                "[[challenges]]\nname = \"x\"\nfaults = [{ kind = \"sensor-bias\", obs = \"theta\", value = 0.05, onsett = 3 }]\n",
            ),
            &["`challenges[0]` (`x`)", "onsett"],
        ),
        (
            "challenge_disturbance_key",
            m(
                "",
                "[[challenges]]\nname = \"x\"\ndisturbances = [{ kind = \"impulse\", body = \"pole\", at = 5, impulse = [0.1, 0.0], when = 3 }]\n",
            ),
            &["`challenges[0]` (`x`)", "when"],
        ),
        (
            "challenge_perturbation_key",
            m(
                "",
                "[[challenges]]\nname = \"x\"\nperturbations = [{ param = \"bodies.pole.mass\", value = 0.2, vaule = 0.3 }]\n",
            ),
            &["`challenges[0]` (`x`)", "vaule"],
        ),
        (
            "challenge_sigma",
            m("", "[[challenges]]\nname = \"x\"\nsigma = 0.3\n"),
            &["`challenges[0]` (`x`): `sigma` does not apply"],
        ),
        (
            "gate_noise_rate",
            m("eval_gate_noise = [{p3 = 0.1}]", ""),
            &["`matrix.eval_gate_noise[0]`", "p3"],
        ),
    ];
    refused(&cases);
}
