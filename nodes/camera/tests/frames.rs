//! Frames of a folder: order, decoding of the PNG layouts, clear errors.
use std::path::Path;

use plume_camera::frames::{list, load};
use plume_camera::params::CameraParams;
use plume_interfaces::std_msgs::Header;

fn write_png(path: &Path, w: u32, h: u32, color: png::ColorType, data: &[u8]) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    e.set_color(color);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(data).unwrap();
}

#[test]
fn folder_frames_in_name_order_as_rgb() {
    let dir = std::env::temp_dir().join(format!("plume_camera_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_png(&dir.join("b.png"), 2, 1, png::ColorType::Grayscale, &[10, 200]);
    write_png(&dir.join("a.PNG"), 1, 2, png::ColorType::Rgba, &[1, 2, 3, 255, 4, 5, 6, 0]);
    write_png(&dir.join("c.png"), 1, 1, png::ColorType::Rgb, &[7, 8, 9]);
    std::fs::write(dir.join("notes.txt"), "not a frame").unwrap();
    std::fs::write(dir.join("d.png"), "not a png either").unwrap();
    let files = list(&dir).unwrap();
    let names: Vec<_> = files.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_owned()).collect();
    assert_eq!(names, ["a.PNG", "b.png", "c.png", "d.png"]);
    let a = load(&files[0]).unwrap();
    assert_eq!((a.width, a.height, a.rgb.as_slice()), (1, 2, [1, 2, 3, 4, 5, 6].as_slice()));
    let b = load(&files[1]).unwrap();
    assert_eq!(b.rgb, [10, 10, 10, 200, 200, 200]);
    assert_eq!(load(&files[2]).unwrap().rgb, [7, 8, 9]);
    let e = load(&files[3]).unwrap_err().to_string();
    assert!(e.contains("d.png") && e.contains("not a readable PNG"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_or_missing_folders_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("plume_camera_empty_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    assert!(list(&dir).unwrap_err().to_string().ends_with("no .png files"));
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(list(&dir).unwrap_err().to_string().contains(&dir.display().to_string()));
}

#[test]
fn camera_info_defaults_to_the_simulator_camera() {
    let p = CameraParams::default();
    let ci = p.camera_info(Header::default(), 640, 480);
    assert_eq!(ci.k, [417.0, 0.0, 320.0, 0.0, 417.0, 240.0, 0.0, 0.0, 1.0]);
    let ci = p.camera_info(Header::default(), 320, 240);
    assert_eq!((ci.k[0], ci.k[2], ci.k[5]), (208.5, 160.0, 120.0));
    let own = CameraParams { fx_px: 500.0, fy_px: 510.0, cx_px: 300.0, cy_px: 250.0, ..Default::default() };
    assert_eq!(own.camera_info(Header::default(), 640, 480).p[..7], [500.0, 0.0, 300.0, 0.0, 0.0, 510.0, 250.0]);
}
