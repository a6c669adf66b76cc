//! The vector env's contracts: thread-count independence, shared worlds, rollout replay, bad calls.
use super::*;
use crate::plant::Backend;

fn batch(n: usize, threads: usize) -> VecEnv {
    let envs = (0..n)
        .map(|_| Env::open("cartpole", Backend::Rapier).unwrap())
        .collect();
    VecEnv::new(envs, threads).unwrap()
}

/// A fixed action schedule over several episodes, returning everything observed.
fn trace(v: &mut VecEnv, steps: usize) -> Vec<f64> {
    let seeds: Vec<u64> = (0..v.len() as u64).map(|i| 7 + i).collect();
    let mut all = v.reset(Some(&seeds)).unwrap().to_vec();
    for t in 0..steps {
        let a: Vec<i64> = (0..v.len())
            .map(|i| ((t * 7 + i * 3) % 5 % 2) as i64)
            .collect();
        v.step(&a).unwrap();
        all.extend_from_slice(v.obs());
        all.extend_from_slice(v.rewards());
        all.extend(v.terminated().iter().map(|&b| b as u8 as f64));
    }
    all
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    // 1 thread: one world of 5 copies; 2: worlds of 3 and 2; 8: a world each.
    let (mut a, mut b, mut c) = (batch(5, 1), batch(5, 2), batch(5, 8));
    assert_eq!(
        (a.shared_worlds(), b.shared_worlds(), c.shared_worlds()),
        (1, 2, 0)
    );
    let one = trace(&mut a, 120);
    let two = trace(&mut b, 120);
    let five = trace(&mut c, 120);
    assert_eq!(one, two);
    assert_eq!(one, five);
}

/// Continuous commands on a shared world: the same as a world per sub-env.
#[test]
fn continuous_plants_share_worlds_without_changing_a_result() {
    let run = |threads: usize| {
        let envs = (0..4)
            .map(|_| Env::open("cartpole-continuous", Backend::Rapier).unwrap())
            .collect();
        let mut v = VecEnv::new(envs, threads).unwrap();
        let shared = v.shared_worlds();
        let mut all = v.reset(Some(&[1, 2, 3, 4])).unwrap().to_vec();
        for t in 0..300 {
            let u: Vec<f64> = (0..4)
                .map(|i| ((t * 5 + i * 7) % 11) as f64 / 5.0 - 1.0)
                .collect();
            v.step_levels(&u).unwrap();
            all.extend_from_slice(v.obs());
            all.extend_from_slice(v.rewards());
        }
        (shared, all)
    };
    let (s1, one) = run(1);
    let (s4, four) = run(4);
    assert_eq!((s1, s4), (1, 0));
    assert_eq!(one, four);
}

#[test]
fn sub_env_replays_a_single_env_with_the_rollout_seeds_and_resets_next_step() {
    let mut v = batch(3, 2);
    v.reset(Some(&[10, 11, 12])).unwrap();
    let mut single = Env::open("cartpole", Backend::Rapier).unwrap();
    let mut y = single.reset(episode_seed(11, 0));
    assert_eq!(&v.obs()[4..8], &y[..]);
    let mut episode = 0;
    let mut was_over = false;
    for _ in 0..200 {
        v.step(&[1, 1, 1]).unwrap();
        if was_over {
            episode += 1;
            y = single.reset(episode_seed(11, episode));
            assert_eq!(v.rewards()[1], 0.0, "the reset step has reward 0");
            assert!(!v.terminated()[1] && !v.truncated()[1]);
        } else {
            let st = single.step(1).unwrap();
            y = st.obs;
            assert_eq!(v.rewards()[1], st.reward);
            assert_eq!(v.terminated()[1], st.terminated);
        }
        assert_eq!(&v.obs()[4..8], &y[..]);
        was_over = v.terminated()[1] || v.truncated()[1];
    }
    assert!(episode >= 3, "pushing right ends episodes quickly");
}

#[test]
fn bad_calls_are_errors_that_change_nothing() {
    let mut v = batch(2, 1);
    assert_eq!(v.step(&[0, 0]), Err(VecEnvError::NotReset));
    v.reset(Some(&[1, 2])).unwrap();
    let before = v.obs().to_vec();
    assert!(matches!(v.step(&[0]), Err(VecEnvError::Length { .. })));
    assert!(matches!(
        v.step(&[0, 2]),
        Err(VecEnvError::Action { index: 1, .. })
    ));
    assert!(matches!(v.step(&[-1, 0]), Err(VecEnvError::Action { .. })));
    assert_eq!(v.obs(), &before[..]);
    assert!(matches!(
        v.reset(Some(&[1])),
        Err(VecEnvError::Length { .. })
    ));
    assert!(matches!(VecEnv::new(vec![], 1), Err(VecEnvError::Empty)));
}
