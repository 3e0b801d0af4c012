//! Any bytes as a frame or an action: readers never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

use chapar_bus::frame::{FrameView, read_action};

fuzz_target!(|data: &[u8]| {
    let _ = read_action(data);
    if let Ok(v) = FrameView::parse(data) {
        for i in 0..v.agents().min(8) {
            let _ = v.sensors(i);
            let _ = v.alive(i);
            if let Ok(inbox) = v.inbox(i) {
                // Messages are read from the frame when asked for: every one must be readable.
                for m in chapar_core::world::Inbox::new(&inbox).iter() {
                    std::hint::black_box(m.bytes.len());
                }
            }
        }
    }
});
