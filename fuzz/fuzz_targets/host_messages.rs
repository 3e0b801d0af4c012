//! The messages a host and the world's machine exchange over zenoh (`chapar_bus::host_wire`),
//! decoded from any bytes: never a panic, and whatever decodes re-encodes to bytes that decode
//! to the same message.
#![no_main]

use chapar_bus::host_wire::{HostAnswers, StartRun, Started, decode, encode};
use libfuzzer_sys::fuzz_target;

fn round_trip<T>(data: &[u8])
where
    T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    if let Ok(msg) = decode::<T>(data) {
        let again = encode(&msg);
        assert_eq!(decode::<T>(&again).as_ref(), Ok(&msg), "a message that does not read back as written");
    }
}

fuzz_target!(|data: &[u8]| {
    round_trip::<StartRun>(data);
    round_trip::<Started>(data);
    round_trip::<HostAnswers>(data);
});
