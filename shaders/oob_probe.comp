#version 460
// Not a renderer kernel: a deliberately faulty one for tests/validation.rs. It writes
// one word at the index the host pushes, past the end of its buffer when the host asks
// for that, so that a test can see GPU-assisted validation catch an out-of-bounds
// access (the layer instruments the shader with a bounds check before each access and
// skips the access when it fails). Without the layer the write would be undefined.
layout(local_size_x = 1) in;
layout(std430, set = 0, binding = 0) buffer Data { uint data[]; };
layout(push_constant) uniform Push { uint index; };

void main() {
    data[index] = 1u;
}
