//! Write the course pictures `crates/sim/docs/{fig4,circle,offroad}.svg`.
//!
//! `cargo run -p fastslow-sim --example course_svgs`

use fastslow_sim::{Course, course_svg};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    std::fs::create_dir_all(&dir)?;
    for name in Course::NAMES {
        let course = Course::by_name(name)?;
        let file = dir.join(format!("{name}.svg"));
        std::fs::write(&file, course_svg(&course))?;
        println!("wrote {}", file.display());
    }
    Ok(())
}
