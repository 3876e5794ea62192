//! Pack a shape set folder into the built-in form:
//! `cargo run --example pack_shapes -- /work/shared/data/shapes/cement140 src/tables/shapes-cement140.bin.gz`
//! (layout in `formats/shapes.md`).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 2 {
        return Err("usage: pack_shapes <shape folder> <out.bin.gz>".into());
    }
    let set = cempack::shape::read_set(std::path::Path::new(&args[0]))?;
    let bytes = cempack::shape::packed::encode(&set)?;
    std::fs::write(&args[1], &bytes)?;
    println!("{}: {} shapes, {} bytes", args[1], set.len(), bytes.len());
    Ok(())
}
