#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    newheel_schemas_fuzz::check::<newheel_schemas::DriveCommand>(data);
});
