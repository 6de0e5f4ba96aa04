//! Writes the N-link elastic-joint chain of [`liectl_tests::chain`] as a `.lie` model on
//! standard output: `chain N [--lagrangian]`.

use liectl_tests::chain;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let form = if args.iter().any(|a| a == "--lagrangian") { chain::Form::Lagrangian } else { chain::Form::Explicit };
    let n = args.iter().find_map(|a| a.parse::<usize>().ok());
    match n {
        Some(n) if (1..=chain::MAX_LINKS).contains(&n) => print!("{}", chain::model(n, form)),
        _ => {
            eprintln!("usage: chain N [--lagrangian]   (N = 1..={})", chain::MAX_LINKS);
            std::process::exit(2);
        }
    }
}
