//! A remote actor distrusts what arrives: weights that do not decode, of another shape or with
//! a value that is not finite are refused and counted, and it keeps its last good ones; a
//! control message that does not decode is ignored and counted, never a reason to stop.

use std::time::{Duration, Instant};

use colav_remote::{ActorLink, LearnerLink, wire};
use colav_shm_types::{Control, WeightsHeader};
use zenoh::Wait;

/// A port for this test alone: loopback, from the process id.
fn endpoint(offset: u16) -> String {
    format!("tcp/127.0.0.1:{}", 20_000 + (std::process::id() % 20_000) as u16 + offset)
}

#[test]
fn bad_weights_and_undecodable_control_are_refused_and_the_actor_goes_on() {
    let (run, at) = ("distrust-test", endpoint(7));
    let mut learner = LearnerLink::listen(run, &at, Duration::ZERO, None).unwrap();
    let mut actor = ActorLink::connect(run, &at, (0, 0), 8, Duration::from_secs(10), None).unwrap();
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("connect/endpoints", format!("[\"{at}\"]")),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    let sender = zenoh::open(c).wait().unwrap();
    let n = 10;
    let header = |version| WeightsHeader { epoch: 1, version, step: 0, len: n as u64 };
    let mut nan = vec![0.25f32; n];
    nan[3] = f32::NAN;
    let mut params = vec![0.5f32; n];
    let start = Instant::now();
    while actor.refused().weights < 3 || actor.refused().control < 1 {
        assert!(start.elapsed() < Duration::from_secs(10), "refused {:?}", actor.refused());
        let key = |k: &str| format!("colav/{run}/{k}");
        sender.put(key("control"), vec![7u8; 15]).wait().unwrap();
        // The three kinds in turn, each the newest when the actor looks.
        let bad = match actor.refused().weights % 3 {
            0 => wire::encode_weights(&header(1), &nan),
            1 => wire::encode_weights(&header(2), &[0.25; 4]),
            _ => vec![1u8; 19],
        };
        sender.put(key("weights"), bad).wait().unwrap();
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(actor.control().unwrap(), None, "an undecodable control is no heartbeat");
        assert_eq!(actor.take_weights(&mut params).unwrap(), None);
        assert_eq!(params, vec![0.5; n], "the last good weights are kept");
    }
    // The learner's own weights and heartbeat still get through.
    let good: Vec<f32> = (0..n).map(|i| i as f32).collect();
    let (mut took, mut beat) = (None, None);
    let start = Instant::now();
    while took.is_none() || beat.is_none() {
        assert!(start.elapsed() < Duration::from_secs(10), "took {took:?}, beat {beat:?}");
        learner.publish_weights(&header(5), &good, true).unwrap();
        learner.beat(&Control { beat: 4, stop: 0, learner_pid: 2, updates: 0 }).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        took = took.or(actor.take_weights(&mut params).unwrap());
        beat = beat.or(actor.control().unwrap());
    }
    assert_eq!(took.unwrap().version, 5);
    assert_eq!(params, good);
    assert_eq!(beat.unwrap().beat, 4);
}
