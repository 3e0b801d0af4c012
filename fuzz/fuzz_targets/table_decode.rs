//! Any bytes as a received table: rows and a claim, or an error, never a panic; what decodes
//! re-encodes to the same rows and claim, and that encoding is stable (a second round trip
//! gives the same bytes).
#![no_main]
use libfuzzer_sys::fuzz_target;

use chapar_core::table::{decode_into, encode_rows};

fuzz_target!(|data: &[u8]| {
    let mut rows = Vec::new();
    if let Ok(claim) = decode_into(data, &mut rows) {
        let mut bytes = Vec::new();
        encode_rows(&rows, claim, &mut bytes);
        let mut again = Vec::new();
        let claim_again = decode_into(&bytes, &mut again).expect("a table we encode decodes");
        assert_eq!(again, rows, "the rows survive a round trip");
        assert_eq!(claim_again, claim, "the claim survives a round trip");
        let mut bytes_again = Vec::new();
        encode_rows(&again, claim_again, &mut bytes_again);
        assert_eq!(bytes_again, bytes, "the encoding is stable");
    }
});
