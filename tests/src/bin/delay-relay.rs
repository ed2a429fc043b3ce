//! A TCP relay that delays every byte by a fixed time each way, for the tests of remote actors
//! over a slow link (this kernel has no netem qdisc). `delay-relay LISTEN UPSTREAM DELAY_MS`:
//! each connection to LISTEN is joined to a new one to UPSTREAM.

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, listen, upstream, delay] = &args[..] else {
        eprintln!("usage: delay-relay LISTEN UPSTREAM DELAY_MS");
        std::process::exit(2);
    };
    let delay = Duration::from_millis(delay.parse().expect("DELAY_MS is a number"));
    let listener = TcpListener::bind(listen).expect("the relay binds");
    for client in listener.incoming().flatten() {
        let Ok(server) = TcpStream::connect(upstream) else { continue };
        for (from, to) in [
            (client.try_clone().expect("clone"), server.try_clone().expect("clone")),
            (server, client),
        ] {
            pump(from, to, delay);
        }
    }
}

/// Bytes read from `from` are written to `to` `delay` after they arrived, in order.
fn pump(mut from: TcpStream, mut to: TcpStream, delay: Duration) {
    let _ = from.set_nodelay(true);
    let _ = to.set_nodelay(true);
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 1 << 16];
        while let Ok(n) = from.read(&mut buf) {
            if n == 0 || tx.send((Instant::now() + delay, buf[..n].to_vec())).is_err() {
                break;
            }
        }
    });
    std::thread::spawn(move || {
        for (due, bytes) in rx {
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            if to.write_all(&bytes).is_err() {
                break;
            }
        }
        let _ = to.shutdown(Shutdown::Both);
    });
}
