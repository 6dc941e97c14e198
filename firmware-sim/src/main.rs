fn main() {
    eprintln!("stencil-sim: nothing here yet");
    std::process::exit(2);
}
