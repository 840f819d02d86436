fn main() {
    println!("ins-health");
}
