//! `cpsbench render` and `rollout --gif` through the real binary: a GIF that
//! decodes with one frame per reset and step, frames that change as the
//! plant moves, and clear errors for bad sizes, rates and paths.

mod common;
use common::*;

/// Decoded frames of a GIF as RGBA buffers, with its size.
fn frames(p: &std::path::Path) -> (u16, u16, Vec<Vec<u8>>) {
    let mut d = gif::DecodeOptions::new();
    d.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = d.read_info(std::fs::File::open(p).unwrap()).unwrap();
    let (w, h) = (dec.width(), dec.height());
    let mut out = Vec::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (w, h), "every frame covers the canvas");
        out.push(f.buffer.to_vec());
    }
    (w, h, out)
}

#[test]
fn render_writes_a_gif_with_a_frame_per_step_that_moves() {
    let dir = tmpdir();
    let gif = dir.path().join("run.gif");
    let csv = dir.path().join("steps.csv");
    let o = cpsbench(&[
        "render",
        "--plant",
        "cartpole",
        "--policy",
        "zero",
        "--episodes",
        "1",
        "--seed",
        "4",
        "--gif-size",
        "160x100",
        "--dump",
        csv.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, h, f) = frames(&gif);
    assert_eq!((w, h), (160, 100));
    // One frame per reset plus one per step: the dump has one row per step.
    // The dump has a row for the start state and one per step, as the GIF has frames.
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert!(
        rows > 3 && rows < 100,
        "pushing left ends CartPole after some steps: {rows}"
    );
    assert_eq!(f.len(), rows, "{}", stdout(&o));
    assert_ne!(
        f[0],
        f[f.len() - 1],
        "the pole fell: the last frame differs"
    );
    assert!(
        stdout(&o).contains(&format!("{} frames", rows)),
        "{}",
        stdout(&o)
    );
}

#[test]
fn rollout_gif_draws_every_plant() {
    let dir = tmpdir();
    for plant in [
        "cartpole-continuous",
        "double-cartpole",
        "quadrotor-2d",
        "ball-beam",
        "mountain-car",
    ] {
        let gif = dir.path().join(format!("{plant}.gif"));
        let csv = dir.path().join(format!("{plant}.csv"));
        let o = cpsbench(&[
            "rollout",
            "--plant",
            plant,
            "--episodes",
            "1",
            "--gif-size",
            "64x48",
            "--dump",
            csv.to_str().unwrap(),
            "--gif",
            gif.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{plant}: {}", stderr(&o));
        let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
        let (_, _, f) = frames(&gif);
        assert_eq!(f.len(), rows, "{plant}");
        assert!(
            f.windows(2).any(|w| w[0] != w[1]),
            "{plant}: the frames never change"
        );
    }
}

#[test]
fn bad_sizes_rates_and_paths_are_refused_naming_the_flag() {
    let dir = tmpdir();
    let gif = dir.path().join("x.gif");
    let g = gif.to_str().unwrap();
    for (args, flag) in [
        (vec!["--gif-size", "0x400"], "--gif-size"),
        (vec!["--gif-size", "600"], "--gif-size"),
        (vec!["--gif-size", "100000x100000"], "--gif-size"),
        (vec!["--gif-size=-5x10"], "--gif-size"),
        (vec!["--gif-fps", "0"], "--gif-fps"),
        (vec!["--gif-fps", "NaN"], "--gif-fps"),
        (vec!["--gif-fps", "1e9"], "--gif-fps"),
    ] {
        let mut a = vec![
            "render",
            "--plant",
            "cartpole",
            "--episodes",
            "1",
            "--out",
            g,
        ];
        a.extend(args.iter().copied());
        let o = cpsbench(&a);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(stderr(&o).contains(flag), "{args:?}: {}", stderr(&o));
        assert!(!gif.exists(), "{args:?}: nothing written on error");
    }
    // Missing folders are created, as for every other output file.
    let nested = dir.path().join("new/dir/x.gif");
    let o = cpsbench(&[
        "render",
        "--plant",
        "cartpole",
        "--out",
        nested.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(nested.is_file());
    // A directory is not a GIF: refused up front, naming the flag.
    let o = cpsbench(&[
        "render",
        "--plant",
        "cartpole",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!o.status.success(), "a directory is not a GIF");
    assert!(stderr(&o).contains("is a directory"), "{}", stderr(&o));
    assert!(dir.path().is_dir());
}
