//! The RTDE driver's per-cycle work: decode the controller's output data package, sample the
//! plan, encode the input package (`RtdeSession::handle`), and the same with the loopback TCP
//! round trip the receive thread adds (the controller writes its package, the driver reads it
//! through the stream decoder, answers, the controller reads the answer).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};

use armada_agent::drivers::rtde::proto::{DataType, Recipe, StreamDecoder, Value, split};
use armada_agent::drivers::rtde::script::ServoProgram;
use armada_agent::drivers::rtde::{RtdeSession, input_names, output_names};
use criterion::{Criterion, criterion_group, criterion_main};

const T0: u64 = 1_800_000_000_000_000_000;
const CYCLE_NS: u64 = 2_000_000;

fn recipes(p: &ServoProgram) -> (Recipe, Recipe) {
    use DataType::*;
    let out_types = [Double, Vector6d, Vector6d, Int32, Int32, Uint32, Int32];
    let output = Recipe {
        id: 1,
        fields: output_names(p).into_iter().zip(out_types).collect(),
    };
    let input = Recipe {
        id: 2,
        fields: input_names(p)
            .into_iter()
            .enumerate()
            .map(|(i, n)| (n, if i < 2 { Int32 } else { Double }))
            .collect(),
    };
    (output, input)
}

/// A session with a stamped command every 2 ms for 10 s ahead, as an agent feeds it.
fn session() -> (RtdeSession, Vec<u8>) {
    let p = ServoProgram::new(77, 500.0, 0.1, 300.0);
    let (output, input) = recipes(&p);
    let mut package = Vec::new();
    output
        .encode_package(
            &[
                Value::Double(1234.5),
                Value::Vector6d([0.1, -1.2, 1.0, -0.5, 0.3, 0.2]),
                Value::Vector6d([0.0; 6]),
                Value::Int32(7),
                Value::Int32(1),
                Value::Uint32(2),
                Value::Int32(77),
            ],
            &mut package,
        )
        .unwrap();
    let mut s = RtdeSession::new(p, output, input).unwrap();
    for k in 0..5000u64 {
        let x = k as f64 * 1e-4;
        s.command(&[x, -x, 0.5 * x, 0.0, 0.2, -x], T0 + k * CYCLE_NS);
    }
    (s, package)
}

fn bench(c: &mut Criterion) {
    c.bench_function(
        "rtde/cycle (decode output package + sample + encode input package)",
        |b| {
            let (mut s, package) = session();
            let payload = split(&package).unwrap().1.to_vec();
            let mut out = Vec::with_capacity(128);
            let mut k = 0u64;
            b.iter(|| {
                // The sample time walks through the 10 s plan and wraps, so each call prunes
                // and samples as a live session does.
                let rx = T0 + (k % 4800) * CYCLE_NS;
                k += 1;
                s.handle(black_box(&payload), rx, &mut out).unwrap();
                black_box(out.len());
            })
        },
    );

    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let mut driver = TcpStream::connect(listener.local_addr().unwrap()).unwrap();
    let (mut controller, _) = listener.accept().unwrap();
    driver.set_nodelay(true).unwrap();
    controller.set_nodelay(true).unwrap();
    c.bench_function("rtde/cycle over loopback TCP (both directions)", |b| {
        let (mut s, package) = session();
        let mut decoder = StreamDecoder::new(4096);
        let mut out = Vec::with_capacity(128);
        let mut buf = vec![0u8; 4096];
        let mut answer = vec![0u8; 4096];
        let mut k = 0u64;
        b.iter(|| {
            let rx = T0 + (k % 4800) * CYCLE_NS;
            k += 1;
            controller.write_all(&package).unwrap();
            let payload = loop {
                if let Some(p) = decoder.next_packet().unwrap() {
                    break p;
                }
                let n = driver.read(&mut buf).unwrap();
                decoder.push(&buf[..n]);
            };
            let payload = split(payload).unwrap().1;
            s.handle(payload, rx, &mut out).unwrap();
            driver.write_all(&out).unwrap();
            let mut got = 0;
            while got < out.len() {
                got += controller.read(&mut answer[got..]).unwrap();
            }
            black_box(got);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
