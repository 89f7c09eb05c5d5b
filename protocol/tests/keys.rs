//! Key expressions: exact layout, build/parse round trip, rejection of everything else.

use armada_protocol::key::{self, Congestion, ParsedKey, Priority, Qos, Reliability};
use armada_protocol::{
    ArmId, CellName, Command, GroupTopic, KeyProblem, MessageKind, PoseSource, ProtocolError,
    SegmentProblem, Stream,
};
use proptest::prelude::*;

use crate::strategies;

fn cell() -> CellName {
    CellName::new("carry").unwrap()
}

fn arm() -> ArmId {
    ArmId::new("master").unwrap()
}

#[test]
fn keys_have_the_documented_layout() {
    let (c, a) = (cell(), arm());
    assert_eq!(
        key::arm(&c, &a, Stream::PosePlanned),
        "armada/carry/master/pose-planned"
    );
    assert_eq!(
        key::arm(&c, &a, Stream::PoseMeasured),
        "armada/carry/master/pose-measured"
    );
    assert_eq!(
        key::arm(&c, &a, Stream::Joints),
        "armada/carry/master/joints"
    );
    assert_eq!(
        key::arm(&c, &a, Stream::Status),
        "armada/carry/master/status"
    );
    assert_eq!(
        key::arm(&c, &a, Stream::Calibration),
        "armada/carry/master/calibration"
    );
    assert_eq!(key::arm(&c, &a, Stream::Speed), "armada/carry/master/speed");
    assert_eq!(key::arm(&c, &a, Stream::Alive), "armada/carry/master/alive");
    assert_eq!(
        key::group(&c, &GroupTopic::Start),
        "armada/carry/_group/start"
    );
    assert_eq!(
        key::group(
            &c,
            &GroupTopic::Hold {
                identity: "master".into()
            }
        ),
        "armada/carry/_group/hold/master"
    );
    assert_eq!(
        key::group(
            &c,
            &GroupTopic::Hold {
                identity: "_launcher".into()
            }
        ),
        "armada/carry/_group/hold/_launcher"
    );
    assert_eq!(
        key::group(&c, &GroupTopic::Resume),
        "armada/carry/_group/resume"
    );
    assert_eq!(
        key::group(&c, &GroupTopic::Shutdown),
        "armada/carry/_group/shutdown"
    );
    assert_eq!(
        key::group(&c, &GroupTopic::Disturb),
        "armada/carry/_group/disturb"
    );
    assert_eq!(key::group_wildcard(&c), "armada/carry/_group/**");
    assert_eq!(key::all_arms(&c, Stream::Alive), "armada/carry/*/alive");
    assert_eq!(key::arm_streams(&c, &a), "armada/carry/master/*");
    assert_eq!(key::cell_wildcard(&c), "armada/carry/**");
}

#[test]
fn streams_have_one_segment_and_parse_back() {
    for s in Stream::ALL {
        assert!(!s.as_str().contains('/'), "{s}");
        assert_eq!(s.as_str().parse::<Stream>().unwrap(), s);
        assert_eq!(s.to_string(), s.as_str());
    }
    assert_eq!(
        "pose/planned".parse::<Stream>(),
        Err(ProtocolError::UnknownStream {
            found: "pose/planned".into()
        })
    );
    assert_eq!(Stream::for_pose(PoseSource::Planned), Stream::PosePlanned);
    assert_eq!(Stream::for_pose(PoseSource::Measured), Stream::PoseMeasured);
}

#[test]
fn each_stream_names_its_message_kind() {
    let kinds: Vec<_> = Stream::ALL.iter().map(|s| s.message_kind()).collect();
    assert_eq!(
        kinds,
        [
            Some(MessageKind::PoseSample),
            Some(MessageKind::PoseSample),
            Some(MessageKind::JointSample),
            Some(MessageKind::ArmStatus),
            Some(MessageKind::Calibration),
            Some(MessageKind::SpeedRequest),
            None,
            Some(MessageKind::Target),
            Some(MessageKind::Disturbance),
            Some(MessageKind::TargetRejected),
            Some(MessageKind::Roster),
        ]
    );
    for k in [
        "armada/carry/_group/start",
        "armada/carry/_group/hold/master",
        "armada/carry/_group/resume",
        "armada/carry/_group/shutdown",
        "armada/carry/_group/disturb",
        "armada/carry/_group/leave",
    ] {
        let group = key::parse(k).unwrap();
        assert_eq!(group.message_kind(), Some(MessageKind::GroupCommand), "{k}");
    }
}

#[test]
fn qos_is_real_time_for_samples_and_reliable_for_everything_else() {
    for s in [
        Stream::PosePlanned,
        Stream::PoseMeasured,
        Stream::Joints,
        Stream::Target,
        Stream::Disturbance,
    ] {
        let q = s.qos().unwrap();
        assert!(q.express, "{s}");
        assert_eq!(q.congestion, Congestion::Drop, "{s}");
        assert_eq!(q.priority, Priority::RealTime, "{s}");
    }
    for s in [Stream::Calibration, Stream::TargetRejected] {
        let q = s.qos().unwrap();
        assert_eq!(q.reliability, Reliability::Reliable, "{s}");
        assert_eq!(q.congestion, Congestion::Block, "{s}");
    }
    for s in [Stream::Status, Stream::Speed, Stream::Roster] {
        assert_eq!(s.qos(), Some(Qos::HEARTBEAT), "{s}");
    }
    assert_eq!(Qos::HEARTBEAT.congestion, Congestion::Drop);
    assert_eq!(Stream::Alive.qos(), None);
    let cmd = key::parse(&key::group(&cell(), &GroupTopic::Resume))
        .unwrap()
        .qos();
    assert_eq!(cmd, Some(Qos::COMMAND));
    assert_eq!(Qos::COMMAND.reliability, Reliability::Reliable);
    assert_eq!(Qos::COMMAND.congestion, Congestion::Block);
}

#[test]
fn group_keys_parse_to_the_group() {
    let parsed = key::parse("armada/carry/_group/hold/_launcher").unwrap();
    let topic = GroupTopic::Hold {
        identity: "_launcher".into(),
    };
    assert_eq!(
        parsed,
        ParsedKey::Group {
            cell: cell(),
            topic: topic.clone()
        }
    );
    assert_eq!(parsed.cell(), &cell());
    assert_eq!(parsed.arm(), None);
    assert_eq!(parsed.to_string(), "armada/carry/_group/hold/_launcher");
    assert_eq!(topic.identity(), Some("_launcher"));
    let start = key::parse("armada/carry/_group/start").unwrap();
    assert_eq!(
        start,
        ParsedKey::Group {
            cell: cell(),
            topic: GroupTopic::Start
        }
    );
    assert_eq!(GroupTopic::Start.identity(), None);
}

fn every_command() -> [Command; 5] {
    [
        Command::Start { at_unix_nanos: 7 },
        Command::Hold {
            reason: "why".into(),
        },
        Command::Resume,
        Command::Shutdown,
        Command::Disturb {
            arm: arm(),
            offset: [0.0, 0.0, 0.01],
            duration: 0.5,
        },
    ]
}

#[test]
fn each_command_kind_has_its_topic_and_no_other_carries_it() {
    for (i, c) in every_command().iter().enumerate() {
        let topic = GroupTopic::of(c, "east");
        assert!(topic.carries(c), "{c:?}");
        for (j, other) in every_command().iter().enumerate() {
            assert_eq!(topic.carries(other), i == j, "{topic:?} carries {other:?}");
        }
    }
    // Only a hold names its sender.
    assert_eq!(
        GroupTopic::of(&every_command()[1], "east"),
        GroupTopic::Hold {
            identity: "east".into()
        }
    );
    assert_eq!(GroupTopic::of(&Command::Resume, "east"), GroupTopic::Resume);
    // A hold is admitted only from the identity its key names; a resume from anyone (the
    // access-control list says who may put on its key).
    let hold = |issuer: &str| armada_protocol::GroupCommand {
        seq: 1,
        issuer: issuer.into(),
        command: every_command()[1].clone(),
    };
    let east = GroupTopic::Hold {
        identity: "east".into(),
    };
    assert!(east.admits(&hold("east")));
    assert!(!east.admits(&hold("m")));
    let resume = armada_protocol::GroupCommand {
        command: Command::Resume,
        ..hold("east")
    };
    assert!(!east.admits(&resume), "a resume on a hold key");
    assert!(GroupTopic::Resume.admits(&resume));
    assert!(!GroupTopic::Shutdown.admits(&resume));
    assert_eq!(key::identity_problem("_launcher"), None);
    assert_eq!(key::identity_problem("r1"), None);
    assert_eq!(key::identity_problem(""), Some(SegmentProblem::Empty));
}

fn problem(key: &str) -> KeyProblem {
    match key::parse(key) {
        Err(ProtocolError::InvalidKey { key: k, problem }) => {
            assert_eq!(k, key);
            problem
        }
        other => panic!("{key:?}: {other:?}"),
    }
}

#[test]
fn malformed_keys_are_rejected_with_the_reason() {
    use KeyProblem as P;
    assert_eq!(problem(""), P::SegmentCount { found: 1 });
    assert_eq!(problem("armada"), P::SegmentCount { found: 1 });
    assert_eq!(problem("armada/carry/master"), P::SegmentCount { found: 3 });
    assert_eq!(
        problem("armada/carry/master/status/extra"),
        P::SegmentCount { found: 5 }
    );
    assert_eq!(
        problem("armada/carry/master/status/"),
        P::SegmentCount { found: 5 }
    );
    assert_eq!(
        problem("/armada/carry/master"),
        P::Root { found: "".into() }
    );
    assert_eq!(
        problem("Armada/carry/master/status"),
        P::Root {
            found: "Armada".into()
        }
    );
    assert_eq!(
        problem("zenoh/carry/master/status"),
        P::Root {
            found: "zenoh".into()
        }
    );
    assert_eq!(
        problem("armada//master/status"),
        P::Cell(SegmentProblem::Empty)
    );
    assert_eq!(
        problem("armada/_carry/master/status"),
        P::Cell(SegmentProblem::Reserved)
    );
    assert_eq!(
        problem("armada/carry/_other/status"),
        P::Arm(SegmentProblem::Reserved)
    );
    assert_eq!(
        problem("armada/carry/ma ster/status"),
        P::Arm(SegmentProblem::InvalidChar { ch: ' ', index: 2 })
    );
    assert_eq!(
        problem("armada/carry/master/pose"),
        P::Stream {
            found: "pose".into()
        }
    );
    assert_eq!(
        problem("armada/carry/master/command"),
        P::Stream {
            found: "command".into()
        }
    );
    for (k, found) in [
        ("armada/carry/_group/status", "status"),
        // The key of version 1's single group command is no longer a group key.
        ("armada/carry/_group/command", "command"),
        ("armada/carry/_group/hold", "hold"),
        ("armada/carry/_group/resume/_launcher", "resume"),
        ("armada/carry/_group/start/master", "start"),
    ] {
        assert_eq!(
            problem(k),
            P::GroupTopic {
                found: found.into()
            },
            "{k}"
        );
    }
    assert_eq!(
        problem("armada/carry/_group/hold/"),
        P::Identity(SegmentProblem::Empty)
    );
    assert!(matches!(
        problem("armada/carry/_group/hold/a.b"),
        P::Identity(SegmentProblem::InvalidChar { .. })
    ));
    assert_eq!(
        problem("armada/carry/master/hold/x"),
        P::SegmentCount { found: 5 }
    );
    assert_eq!(
        problem("armada/carry/_group/hold/x/y"),
        P::SegmentCount { found: 6 }
    );
}

#[test]
fn wildcard_keys_are_not_concrete_keys() {
    let (c, a) = (cell(), arm());
    for k in [
        key::all_arms(&c, Stream::Status),
        key::arm_streams(&c, &a),
        key::cell_wildcard(&c),
        "armada/*/master/status".to_owned(),
        "armada/$*/master/status".to_owned(),
    ] {
        assert!(key::parse(&k).is_err(), "{k}");
    }
}

#[test]
fn a_long_bad_key_is_clipped_in_the_error() {
    let k = format!("armada/{}/x/status", "c".repeat(1000));
    match key::parse(&k) {
        Err(ProtocolError::InvalidKey { key, problem }) => {
            assert!(key.chars().count() <= 257, "{}", key.len());
            assert_eq!(
                problem,
                KeyProblem::Cell(SegmentProblem::TooLong { len: 1000 })
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn names_compare_with_strings_both_ways() {
    let a = arm();
    let (same, other) = (String::from("master"), String::from("slave"));
    assert_eq!(a, "master");
    assert_eq!(a, *"master");
    assert_eq!(a, same);
    assert_eq!("master", a);
    assert_eq!(*"master", a);
    assert_eq!(same, a);
    assert_ne!(a, "slave");
    assert_ne!("slave", a);
    assert_ne!(a, other);
    assert_ne!(other, a);
    let c = cell();
    let text = c.to_string();
    assert_eq!(c, text);
    assert_eq!(text, c);
}

#[test]
fn the_segment_rule_is_public_and_is_the_names_rule() {
    for s in ["rack-2", "_group", "", "a/b", &"x".repeat(65)] {
        assert_eq!(
            armada_protocol::segment_problem(s).is_none(),
            ArmId::new(s).is_ok(),
            "{s:?}"
        );
        assert_eq!(
            armada_protocol::segment_problem(s).is_none(),
            CellName::new(s).is_ok(),
            "{s:?}"
        );
    }
    assert_eq!(
        armada_protocol::segment_problem("_x"),
        Some(SegmentProblem::Reserved)
    );
}

proptest! {
    #[test]
    fn arm_keys_round_trip(c in strategies::cell_name(), a in strategies::arm_id(), s in strategies::stream()) {
        let k = key::arm(&c, &a, s);
        let parsed = key::parse(&k).unwrap();
        prop_assert_eq!(parsed.to_string(), k.clone());
        prop_assert_eq!(parsed.cell(), &c);
        prop_assert_eq!(parsed.arm(), Some(&a));
        prop_assert_eq!(&parsed, &ParsedKey::Arm { cell: c, arm: a, stream: s });
        prop_assert_eq!(k.parse::<ParsedKey>().unwrap(), parsed);
    }

    #[test]
    fn group_keys_round_trip(c in strategies::cell_name(), a in strategies::arm_id(), operator in "_[a-z0-9-]{1,20}") {
        for topic in [
            GroupTopic::Start,
            GroupTopic::Hold { identity: a.to_string() },
            GroupTopic::Hold { identity: operator.clone() },
            GroupTopic::Resume,
            GroupTopic::Shutdown,
            GroupTopic::Disturb,
        ] {
            let k = key::group(&c, &topic);
            let parsed = key::parse(&k).unwrap();
            prop_assert_eq!(parsed.to_string(), k);
            prop_assert_eq!(parsed, ParsedKey::Group { cell: c.clone(), topic });
        }
    }

    /// Parsing never panics, and whatever parses prints back to the same key.
    #[test]
    fn parse_is_total_and_canonical(k in "[a-z_*/$#?-]{0,40}|armada/[a-z_]{0,5}/[a-z_]{0,7}/[a-z-]{0,14}|armada/[a-z]{1,5}/_group/hold/[a-z_./]{0,8}") {
        if let Ok(parsed) = key::parse(&k) {
            prop_assert_eq!(parsed.to_string(), k);
        }
    }
}
