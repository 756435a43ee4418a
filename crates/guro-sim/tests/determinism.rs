//! Bitwise determinism: seeds, threads, parallel vs sequential, snapshots.

use guro_sim::{Task, Worlds, make_task};
use rand::{RngExt, SeedableRng};

/// A reproducible action sequence (the same for every run of a test).
fn actions(n: usize, act_dim: usize, steps: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..steps).map(|_| (0..n * act_dim).map(|_| rng.random_range(-0.6..0.6)).collect()).collect()
}

/// Bit patterns of everything the worlds expose after each step.
fn trace(worlds: &mut Worlds, acts: &[Vec<f64>], parallel: bool) -> Vec<u64> {
    let mut out = Vec::new();
    for a in acts {
        if parallel {
            worlds.step(a).unwrap()
        } else {
            worlds.step_sequential(a).unwrap()
        }
        out.extend(worlds.observations().iter().map(|v| v.to_bits()));
        out.extend(worlds.rewards().iter().map(|v| v.to_bits()));
        out.extend(worlds.dones().iter().map(|&d| d as u64));
        for i in 0..worlds.len() {
            out.extend(worlds.world(i).data().qpos().iter().map(|v| v.to_bits()));
        }
    }
    out
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()
}

#[test]
fn same_seed_gives_a_bitwise_identical_episode() {
    let task = make_task("uneven", 3).unwrap();
    let acts = actions(3, 12, 120, 9);
    let a = trace(&mut Worlds::new(task.clone(), 3, 11), &acts, true);
    let b = trace(&mut Worlds::new(make_task("uneven", 3).unwrap(), 3, 11), &acts, true);
    assert_eq!(a, b);
    let c = trace(&mut Worlds::new(task, 3, 12), &acts, true);
    assert_ne!(a, c, "a different seed should give different resets");
}

#[test]
fn one_and_two_threads_and_sequential_are_bitwise_identical() {
    let task = make_task("stairs", 0).unwrap();
    // enough steps for random actions to make some worlds fall and auto-reset
    let acts = actions(4, 12, 300, 1);
    let seq = trace(&mut Worlds::new(task.clone(), 4, 5), &acts, false);
    let one = pool(1).install(|| trace(&mut Worlds::new(task.clone(), 4, 5), &acts, true));
    let two = pool(2).install(|| trace(&mut Worlds::new(task.clone(), 4, 5), &acts, true));
    assert_eq!(seq, one);
    assert_eq!(seq, two);
}

#[test]
fn snapshot_restore_round_trip_is_bitwise() {
    let task = make_task("incline", 0).unwrap();
    let acts = actions(2, 12, 80, 2);
    let mut worlds = Worlds::new(task.clone(), 2, 0);
    for a in &acts[..40] {
        worlds.step(a).unwrap();
    }
    let snap = worlds.snapshot();
    let first = trace(&mut worlds, &acts[40..], true);
    worlds.restore(&snap).unwrap();
    let second = trace(&mut worlds, &acts[40..], true);
    assert_eq!(first, second);
    // a restored snapshot reproduces the state vector itself
    assert_eq!(worlds.snapshot().len(), 2);
}

#[test]
fn a_snapshot_through_json_resumes_bitwise_with_the_random_streams() {
    // random actions on stairs make worlds fall, so the resets (which draw from each world's
    // generator) happen after the restore
    let task = make_task("stairs", 0).unwrap();
    let acts = actions(3, 12, 300, 4);
    let mut worlds = Worlds::new(task.clone(), 3, 8);
    for a in &acts[..60] {
        worlds.step(a).unwrap();
    }
    let json = serde_json::to_string(&worlds.snapshot()).unwrap();
    let first = trace(&mut worlds, &acts[60..], true);
    let snaps: Vec<guro_sim::WorldSnapshot> = serde_json::from_str(&json).unwrap();
    let mut fresh = Worlds::new(task, 3, 99);
    fresh.restore(&snaps).unwrap();
    let second = trace(&mut fresh, &acts[60..], true);
    assert_eq!(first, second);
    assert!(fresh.world(0).episodes() > 0, "the test should cross a reset");
}

#[test]
fn terminal_observations_are_the_last_of_each_ended_episode() {
    let task = make_task("stairs", 0).unwrap();
    let acts = actions(3, 12, 300, 4);
    let mut worlds = Worlds::new(task.clone(), 3, 8);
    let mut reference = Worlds::new(task.clone(), 3, 8);
    let mut ended = 0;
    let od = task.obs_dim();
    for a in &acts {
        // the reference world, stepped without a reset, shows what the last observation was
        let before = reference.snapshot();
        worlds.step(a).unwrap();
        for i in 0..3 {
            let t = &worlds.terminal_observations()[i * od..(i + 1) * od];
            if worlds.dones()[i] {
                ended += 1;
                let mut w = guro_sim::World::new(task.as_ref(), 0, 0);
                w.restore(&before[i]).unwrap();
                w.step_no_reset(task.as_ref(), &a[i * 12..(i + 1) * 12]);
                let mut last = vec![0.0; od];
                w.observe(task.as_ref(), &mut last);
                assert_eq!(t, last.as_slice());
                assert_ne!(t, &worlds.observations()[i * od..(i + 1) * od]);
            } else {
                assert_eq!(t, &worlds.observations()[i * od..(i + 1) * od]);
            }
        }
        reference.step(a).unwrap();
    }
    assert!(ended > 0, "random actions should end some episodes");
}

#[test]
fn state_vector_restore_then_step_matches_bit_for_bit() {
    let task = make_task("flat", 0).unwrap();
    let mut data = guro_sim::new_data(task.model());
    let mut rng = guro_sim::SimRng::seed_from_u64(0);
    task.reset(&mut data, &mut rng);
    let mut s = Vec::new();
    task.apply_action(&mut data, &[0.3; 12]);
    guro_sim::state::capture(&data, &mut s);
    for _ in 0..5 {
        data.step();
    }
    let after: Vec<u64> = data.qpos().iter().chain(data.qvel()).map(|v| v.to_bits()).collect();
    let mut fresh = guro_sim::new_data(task.model());
    guro_sim::state::restore(&mut fresh, &s).unwrap();
    for _ in 0..5 {
        fresh.step();
    }
    let again: Vec<u64> = fresh.qpos().iter().chain(fresh.qvel()).map(|v| v.to_bits()).collect();
    assert_eq!(after, again);
    assert!(guro_sim::state::restore(&mut fresh, &s[1..]).is_err());
}
