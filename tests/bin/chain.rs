//! Writes the N-link elastic-joint chain of [`liectl_tests::chain`] as a `.lie` model on
//! standard output: `chain N [--lagrangian] [--name NAME]` (the name `chainN` by default).

use liectl_tests::chain;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let form = if args.iter().any(|a| a == "--lagrangian") { chain::Form::Lagrangian } else { chain::Form::Explicit };
    let n = args.iter().find_map(|a| a.parse::<usize>().ok());
    let name = args.iter().position(|a| a == "--name").and_then(|i| args.get(i + 1));
    match n {
        Some(n) if (1..=chain::MAX_LINKS).contains(&n) => {
            let name = name.cloned().unwrap_or_else(|| format!("chain{n}"));
            print!("{}", chain::model(n, form, &name));
        }
        _ => {
            eprintln!("usage: chain N [--lagrangian] [--name NAME]   (N = 1..={})", chain::MAX_LINKS);
            std::process::exit(2);
        }
    }
}
