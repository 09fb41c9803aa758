//! A minimal SPIR-V reader for the tests that check compiled kernels against the host:
//! the instruction stream, and the names (`OpName`) and decorations (`OpDecorate`) most
//! checks look things up by. The format: a 5-word header, then instructions whose first
//! word holds the word count (high 16 bits) and the opcode (low 16 bits).
use std::collections::HashMap;

pub const OP_NAME: u32 = 5;
pub const OP_MEMBER_NAME: u32 = 6;
pub const OP_TYPE_IMAGE: u32 = 25;
pub const OP_TYPE_SAMPLER: u32 = 26;
pub const OP_TYPE_SAMPLED_IMAGE: u32 = 27;
pub const OP_TYPE_ARRAY: u32 = 28;
pub const OP_TYPE_RUNTIME_ARRAY: u32 = 29;
pub const OP_TYPE_STRUCT: u32 = 30;
pub const OP_TYPE_POINTER: u32 = 32;
pub const OP_CONSTANT: u32 = 43;
pub const OP_VARIABLE: u32 = 59;
pub const OP_ACCESS_CHAIN: u32 = 65;
pub const OP_IN_BOUNDS_ACCESS_CHAIN: u32 = 66;
pub const OP_DECORATE: u32 = 71;
pub const OP_MEMBER_DECORATE: u32 = 72;
pub const OP_IMAGE_SAMPLE_EXPLICIT_LOD: u32 = 88;
/// OpConstantTrue .. OpSpecConstantOp (41..=52): SPIR-V's constant instructions, what
/// Vulkan calls a constant integral expression when the type is an integer.
pub const CONSTANT_OPS: std::ops::RangeInclusive<u32> = 41..=52;

pub const DECORATION_SPEC_ID: u32 = 1;
pub const DECORATION_ARRAY_STRIDE: u32 = 6;
pub const DECORATION_BINDING: u32 = 33;
pub const DECORATION_DESCRIPTOR_SET: u32 = 34;
pub const DECORATION_OFFSET: u32 = 35;

pub const STORAGE_CLASS_UNIFORM_CONSTANT: u32 = 0;
pub const STORAGE_CLASS_UNIFORM: u32 = 2;
pub const STORAGE_CLASS_STORAGE_BUFFER: u32 = 12;

/// One module's words, checked for the SPIR-V magic number.
pub struct Module {
    words: Vec<u32>,
}

/// One instruction: its opcode and all its words (the first is the opcode word, so an
/// instruction's operand k is `words[k + 1]`).
pub struct Instruction<'a> {
    pub op: u32,
    pub words: &'a [u32],
}

impl Module {
    pub fn new(spv: &[u8]) -> Module {
        let words: Vec<u32> = spv
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(words[0], 0x0723_0203, "SPIR-V magic");
        Module { words }
    }

    pub fn instructions(&self) -> impl Iterator<Item = Instruction<'_>> {
        let mut i = 5;
        std::iter::from_fn(move || {
            let first = *self.words.get(i)?;
            let count = (first >> 16) as usize;
            let words = &self.words[i..i + count];
            i += count;
            Some(Instruction {
                op: first & 0xffff,
                words,
            })
        })
    }

    /// Each `OpName`'d id's name.
    pub fn names(&self) -> HashMap<u32, String> {
        self.instructions()
            .filter(|ins| ins.op == OP_NAME)
            .map(|ins| (ins.words[1], string(&ins.words[2..])))
            .collect()
    }

    /// The literal of each id decorated with `decoration` (SpecId, Binding, …).
    pub fn decorations(&self, decoration: u32) -> HashMap<u32, u32> {
        self.instructions()
            .filter(|ins| ins.op == OP_DECORATE && ins.words[2] == decoration)
            .map(|ins| (ins.words[1], ins.words[3]))
            .collect()
    }
}

/// A nul-terminated literal string.
pub fn string(words: &[u32]) -> String {
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}
