//! Challenge axes of a matrix through the real binary: levels, a perturbation
//! sweep and a named fault set become labelled evaluation rows of every cell
//! they apply to, the report gets their table and robustness figure, and a
//! challenge that does not fit a plant is refused when the matrix is read.

mod common;
use common::*;

#[test]
fn levels_sweeps_and_fault_sets_are_evaluated_and_reported() {
    let d = tmpdir();
    let out = d.path().join("out");
    let o = matrix_cmd(
        &manifest("tests/matrices/challenges.toml"),
        &out,
        &["--jobs", "2"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let eval = std::fs::read_to_string(out.join("cells/cartpole__mlp-8__s0__n0/eval.csv")).unwrap();
    let labels: Vec<&str> = eval
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(8).unwrap())
        .collect();
    assert_eq!(
        labels,
        [
            "",
            "",
            "none",
            "easy",
            "hard",
            "pole-mass=0.05",
            "pole-mass=0.1",
            "pole-mass=0.4",
            "theta-bias"
        ],
        "{eval}"
    );
    // The pendulum gets the levels only.
    let eval = std::fs::read_to_string(out.join("cells/pendulum__mlp-8__s0__n0/eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 1 + 2 + 3, "{eval}");
    // `none` is the main evaluation at the first σ: the same episodes, the same numbers.
    let rows: Vec<Vec<&str>> = eval
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows[0][3..8], rows[2][3..8], "{eval}");
    // Summary tables keep the main rows only; the report has the challenge section and figure.
    let o = cpsbench(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(md.contains("## Challenges"), "{md}");
    assert!(
        md.contains("| agent | actions | none | easy | hard | theta-bias |"),
        "{md}"
    );
    assert!(md.contains("return vs `bodies.pole.mass`"), "{md}");
    assert!(
        out.join("report/robustness_cartpole_pole-mass.png")
            .exists()
    );
    assert!(
        out.join("report/robustness_cartpole_pole-mass.svg")
            .exists()
    );
}

#[test]
fn a_challenge_that_does_not_fit_a_plant_is_refused_up_front() {
    let d = tmpdir();
    let cases = [
        ("levels = [\"brutal\"]", "", "unknown level `brutal`"),
        (
            "",
            "[[sweeps]]\nname = \"m\"\nparam = \"bodies.pole.mass\"\nvalues = [0.1]\n",
            "unknown parameter `bodies.pole.mass`",
        ),
        (
            "",
            "[[challenges]]\nname = \"x\"\nfaults = [{ kind = \"sensor-bias\", obs = \"theta\", value = 1.0 }]\n",
            "unknown observation `theta`",
        ),
        ("", "[[challenges]]\nfaults = []\n", "needs a `name`"),
        (
            "",
            "[[sweeps]]\nname = \"m\"\nplants = [\"acrobot\"]\nparam = \"gravity\"\nvalues = [1.0]\n",
            "not in `matrix.plants`",
        ),
    ];
    for (i, (extra_matrix, tail, want)) in cases.iter().enumerate() {
        let text = format!(
            "[matrix]\nname = \"bad\"\nplants = [\"pendulum\"]\nseeds = [0]\neval_noise = [0.0]\neval_episodes = 2\n{extra_matrix}\n\n[[agents]]\nname = \"m\"\nagent = \"classical\"\nhidden = 4\nepisodes = 2\n\n{tail}"
        );
        let f = d.path().join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let o = matrix_cmd(&f, &d.path().join(format!("o{i}")), &[]);
        assert_eq!(o.status.code(), Some(1), "case {i}");
        let e = stderr(&o);
        assert!(e.contains(want), "case {i}: wanted `{want}` in:\n{e}");
    }
}
