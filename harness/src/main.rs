use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = pyramidbench::cli::Cli::parse();
    match pyramidbench::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", pyramidbench::cli::one_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
