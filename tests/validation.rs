//! The validation plumbing can fail: a deliberately invalid Vulkan call must reach the
//! message log that every GPU test checks.
mod common;

use ash::vk;

#[test]
fn an_invalid_call_is_reported() {
    let (ctx, messages) = common::validated_context();
    // A buffer of size 0 violates VUID-VkBufferCreateInfo-size-00912.
    let info = vk::BufferCreateInfo::default()
        .size(0)
        .usage(vk::BufferUsageFlags::STORAGE_BUFFER);
    // SAFETY: deliberately invalid parameters, to provoke the validation layer; the
    // handle (if the driver returns one) is destroyed straight away.
    unsafe {
        if let Ok(b) = ctx.device.create_buffer(&info, None) {
            ctx.device.destroy_buffer(b, None);
        }
    }
    drop(ctx);
    let m = messages.lock().unwrap();
    assert!(
        m.iter()
            .any(|s| s.contains("VUID-VkBufferCreateInfo-size-00912")),
        "no validation message: {m:?}"
    );
}
