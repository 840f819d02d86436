//! Prints the topics, counts, notes and damage of a bag (a `.mcap` file or a rosbag2
//! directory): `cargo run --example bag_info -- PATH...`.

use ins_health::bag::BagReader;

fn main() {
    let mut failed = false;
    for path in std::env::args().skip(1) {
        println!("== {path}");
        match BagReader::open_recover(&path) {
            Ok(reader) => {
                for t in reader.topics() {
                    println!(
                        "topic {} [{}] {} msgs hash={:?}",
                        t.name, t.type_name, t.message_count, t.type_hash
                    );
                }
                println!("messages: {}", reader.messages().len());
                for n in reader.notes() {
                    println!("note ({:?}): {n}", n.kind);
                }
                for d in reader.damage() {
                    println!("damage: {d}");
                    failed = true;
                }
            }
            Err(e) => {
                println!("error: {e}");
                failed = true;
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
