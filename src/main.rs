fn main() {
    println!("nsa-cosim: under construction");
}
