//! The EGM driver's per-cycle work: decode an `EgmRobot`, sample the plan, encode the
//! `EgmSensor` (`EgmSession::handle`), and the same with the loopback UDP round trip the
//! receive thread adds (send the robot's datagram, receive it, answer, receive the answer).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::net::{SocketAddr, UdpSocket};

use armada_agent::drivers::egm::EgmSession;
use armada_agent::drivers::egm::proto::{
    EgmClock, EgmFeedBack, EgmHeader, EgmJoints, EgmMciState, EgmMotorState, EgmRapidCtrlExecState,
    EgmRobot, MessageType,
};
use criterion::{Criterion, criterion_group, criterion_main};
use prost::Message;

const T0: u64 = 1_800_000_000_000_000_000;
const CYCLE_NS: u64 = 4_000_000;

fn robot(seqno: u32) -> Vec<u8> {
    EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(seqno),
            tm: Some(seqno.wrapping_mul(4)),
            mtype: Some(MessageType::Data as i32),
        }),
        feed_back: Some(EgmFeedBack {
            joints: Some(EgmJoints {
                joints: vec![10.0, -20.0, 30.0, 0.5, 45.0, -90.0],
            }),
            time: Some(EgmClock {
                sec: 1_800_000_000,
                usec: u64::from(seqno) * 4000 % 1_000_000,
            }),
            ..Default::default()
        }),
        motor_state: Some(EgmMotorState { state: 1 }),
        mci_state: Some(EgmMciState { state: 3 }),
        rapid_exec_state: Some(EgmRapidCtrlExecState { state: 2 }),
        mci_convergence_met: Some(true),
        ..Default::default()
    }
    .encode_to_vec()
}

/// A session with a stamped command every 4 ms for 10 s ahead, as an agent feeds it.
fn session() -> EgmSession {
    let mut s = EgmSession::new(6);
    for k in 0..2500u64 {
        let x = k as f64 * 1e-3;
        s.command(&[x, -x, 0.5 * x, 0.0, 0.2, -x], T0 + k * CYCLE_NS);
    }
    s
}

fn bench(c: &mut Criterion) {
    let from = SocketAddr::from(([127, 0, 0, 1], 6511));
    let bytes = robot(1);
    c.bench_function(
        "egm/cycle (decode EgmRobot + sample + encode EgmSensor)",
        |b| {
            let mut s = session();
            let mut out = Vec::with_capacity(256);
            let mut k = 0u64;
            b.iter(|| {
                // The sample time walks through the 10 s plan and wraps, so each call prunes and
                // samples as a live session does.
                let rx = T0 + (k % 2400) * CYCLE_NS;
                k += 1;
                s.handle(black_box(&bytes), from, rx, &mut out).unwrap();
                black_box(out.len());
            })
        },
    );

    let controller = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sensor = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (to_sensor, to_controller) = (
        sensor.local_addr().unwrap(),
        controller.local_addr().unwrap(),
    );
    c.bench_function("egm/cycle over loopback UDP (both directions)", |b| {
        let mut s = session();
        let mut out = Vec::with_capacity(256);
        let mut buf = vec![0u8; 2048];
        let mut k = 0u64;
        b.iter(|| {
            let rx = T0 + (k % 2400) * CYCLE_NS;
            k += 1;
            controller.send_to(&bytes, to_sensor).unwrap();
            let (n, src) = sensor.recv_from(&mut buf).unwrap();
            s.handle(&buf[..n], src, rx, &mut out).unwrap();
            sensor.send_to(&out, to_controller).unwrap();
            black_box(controller.recv_from(&mut buf).unwrap());
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
