//! Draws the peers experiment's chart from its CSV (`research/scripts/peers.sh` runs it).
//! Run: `cargo run --release -p colav-research --example peers_plot -- PEERS.csv OUT.png`

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [csv, png] = args.as_slice() else {
        eprintln!("usage: peers_plot PEERS.csv OUT.png");
        return ExitCode::from(2);
    };
    match colav_research::peers::peers(csv, png) {
        Ok(path) => {
            println!("{}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
