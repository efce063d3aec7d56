// The generator behind crate::gpu (whose docs say what it is for): the description of a
// struct's members, the macros that define a struct and its description at once, and the
// writers of the CUDA and WGSL declarations. build.rs `include!`s this file (hence no `//!`
// docs and nothing but std and bytemuck), and the crate compiles it as `crate::gpu::declare`.

use std::fmt::Write as _;
use std::marker::PhantomData;

/// A scalar the kernels share with the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    F32,
    U32,
    I32,
    /// CUDA only: WGSL has no 64-bit integers.
    U64,
}

impl Scalar {
    fn cuda(self) -> &'static str {
        match self {
            Scalar::F32 => "float",
            Scalar::U32 => "unsigned",
            Scalar::I32 => "int",
            Scalar::U64 => "unsigned long long",
        }
    }

    /// CUDA's vector of four, which `[T; 4]` becomes (aligned to 16 bytes: the offset checks
    /// catch one that Rust places elsewhere).
    fn cuda_vec4(self) -> Option<&'static str> {
        match self {
            Scalar::F32 => Some("float4"),
            Scalar::U32 => Some("uint4"),
            Scalar::I32 => Some("int4"),
            Scalar::U64 => None,
        }
    }

    fn wgsl(self) -> Option<&'static str> {
        match self {
            Scalar::F32 => Some("f32"),
            Scalar::U32 => Some("u32"),
            Scalar::I32 => Some("i32"),
            Scalar::U64 => None,
        }
    }
}

/// How a kernel uses the memory behind a pointer argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Only reads it: `const T* __restrict__`.
    Read,
    /// Reads and writes it, through no other argument: `T* __restrict__`.
    Write,
    /// Reads and writes it, and another argument may point to the same memory: `T*`.
    Aliased,
}

/// The type of a member as the kernels see it.
#[derive(Debug, Clone, PartialEq)]
pub enum Ty {
    Scalar(Scalar),
    Array(Box<Ty>, usize),
    /// A struct of the definitions, by name, and whether it holds an array of vectors or of
    /// structs (which kernels index at run time).
    Struct(&'static str, bool),
    /// A device pointer (CUDA only).
    Pointer(Box<Ty>, Access),
}

/// A Rust type with a CUDA or WGSL counterpart.
pub trait GpuType {
    fn ty() -> Ty;
}

macro_rules! scalar_types {
    ($($t:ty => $s:ident),*) => {
        $(impl GpuType for $t {
            fn ty() -> Ty {
                Ty::Scalar(Scalar::$s)
            }
        })*
    };
}
scalar_types!(f32 => F32, u32 => U32, i32 => I32, u64 => U64);

impl<T: GpuType, const N: usize> GpuType for [T; N] {
    fn ty() -> Ty {
        Ty::Array(Box::new(T::ty()), N)
    }
}

/// A device address as the kernels take it. [`Ptr`], [`PtrMut`] and [`PtrAliased`] say how the
/// kernel uses the memory, `T` what it holds.
pub trait DevicePointer<T> {
    fn from_address(address: u64) -> Self;
}

macro_rules! pointers {
    ($($(#[doc = $doc:literal])* $name:ident => $access:ident),*) => {
        $(
            $(#[doc = $doc])*
            #[repr(transparent)]
            pub struct $name<T> {
                address: u64,
                to: PhantomData<fn() -> T>,
            }

            impl<T> DevicePointer<T> for $name<T> {
                fn from_address(address: u64) -> Self {
                    Self { address, to: PhantomData }
                }
            }

            impl<T> std::fmt::Debug for $name<T> {
                fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                    write!(f, "{}({:#x})", stringify!($name), self.address)
                }
            }

            impl<T: GpuType> GpuType for $name<T> {
                fn ty() -> Ty {
                    Ty::Pointer(Box::new(T::ty()), Access::$access)
                }
            }
        )*
    };
}
pointers!(
    /// A pointer to memory the kernel only reads ([`Access::Read`]).
    Ptr => Read,
    /// A pointer to memory the kernel writes, through no other argument ([`Access::Write`]).
    PtrMut => Write,
    /// A pointer to memory the kernel writes that another argument may point to as well
    /// ([`Access::Aliased`]).
    PtrAliased => Aliased
);

/// A member of a struct: its name, type, offset in Rust's layout and doc comment.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub name: &'static str,
    pub ty: Ty,
    pub offset: usize,
    pub doc: &'static str,
}

/// A struct's members in order, its size and alignment in Rust's layout and its doc comment.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub name: &'static str,
    pub members: Vec<Member>,
    pub size: usize,
    pub align: usize,
    pub doc: &'static str,
}

/// A struct of the definitions.
pub trait GpuStruct: GpuType {
    fn layout() -> Layout;
}

/// The argument struct of the CUDA kernel [`KernelArgs::KERNEL`], its only parameter.
pub trait KernelArgs: GpuStruct {
    const KERNEL: &'static str;
}

/// A constant the kernels share with the host.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constant {
    pub name: &'static str,
    pub value: ConstantValue,
}

/// The value of a [`Constant`]: a `u32`, or an `f32`, which the declarations write in the
/// shortest digits that read back as the same `f32` (Rust's `Debug`), as an `f32` literal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConstantValue {
    U32(u32),
    F32(f32),
}

impl From<u32> for ConstantValue {
    fn from(v: u32) -> Self {
        ConstantValue::U32(v)
    }
}

impl From<f32> for ConstantValue {
    fn from(v: f32) -> Self {
        ConstantValue::F32(v)
    }
}

impl Constant {
    /// Its CUDA declaration.
    fn cuda(&self) -> String {
        match self.value {
            ConstantValue::U32(v) => format!("constexpr unsigned {} = {v};", self.name),
            ConstantValue::F32(v) => format!("constexpr float {} = {v:?}f;", self.name),
        }
    }

    /// Its WGSL declaration.
    fn wgsl(&self) -> String {
        match self.value {
            ConstantValue::U32(v) => format!("const {}: u32 = {v}u;", self.name),
            ConstantValue::F32(v) => format!("const {}: f32 = {v:?}f;", self.name),
        }
    }
}

/// The [`GpuType`] and [`GpuStruct`] of a struct of the definitions.
macro_rules! struct_layout {
    ($name:ident [$($doc:literal)*] { $([$($member_doc:literal)*] $member:ident: $ty:ty),* }) => {
        impl $crate::gpu::declare::GpuType for $name {
            fn ty() -> $crate::gpu::declare::Ty {
                let indexed = <Self as $crate::gpu::declare::GpuStruct>::layout()
                    .members
                    .iter()
                    .any(|m| m.ty.is_array_of_aggregates());
                $crate::gpu::declare::Ty::Struct(stringify!($name), indexed)
            }
        }

        impl $crate::gpu::declare::GpuStruct for $name {
            fn layout() -> $crate::gpu::declare::Layout {
                $crate::gpu::declare::Layout {
                    name: stringify!($name),
                    members: vec![$($crate::gpu::declare::Member {
                        name: stringify!($member).trim_start_matches("r#"),
                        ty: <$ty as $crate::gpu::declare::GpuType>::ty(),
                        offset: ::core::mem::offset_of!($name, $member),
                        doc: concat!($($member_doc, "\n"),*),
                    }),*],
                    size: ::core::mem::size_of::<$name>(),
                    align: ::core::mem::align_of::<$name>(),
                    doc: concat!($($doc, "\n"),*),
                }
            }
        }
    };
}
pub(crate) use struct_layout;

/// Defines structs that the host and the kernels share, `#[repr(C, align(16))]` and `Pod`,
/// and `layouts()`, their layouts in order, from which build.rs writes their CUDA and WGSL
/// declarations. Each is a multiple of 16 bytes, as uniform buffers want: a `pad` member of
/// u32s makes up the rest. The alignment is CUDA's for a struct that holds a float4, and the
/// CUDA declarations give it to every struct, so that a struct sits at the same offset on both
/// sides wherever it is a member.
macro_rules! gpu_structs {
    ($(
        $(#[doc = $doc:literal])*
        pub struct $name:ident {
            $($(#[doc = $member_doc:literal])* pub $member:ident: $ty:ty,)*
        }
    )*) => {
        $(
            $(#[doc = $doc])*
            #[repr(C, align(16))]
            #[derive(Debug, Clone, Copy, PartialEq, ::bytemuck::Pod, ::bytemuck::Zeroable)]
            pub struct $name {
                $($(#[doc = $member_doc])* pub $member: $ty,)*
            }

            const _: () = assert!(
                0 $(+ ::core::mem::size_of::<$ty>())* == ::core::mem::size_of::<$name>(),
                concat!(
                    stringify!($name),
                    "'s members must add up to a multiple of 16 bytes (its alignment): ",
                    "grow or shrink its `pad`"
                )
            );

            $crate::gpu::declare::struct_layout!(
                $name [$($doc)*] { $([$($member_doc)*] $member: $ty),* }
            );
        )*

        /// The layouts of this module's shared structs, in order, for build.rs.
        #[allow(dead_code)]
        pub fn layouts() -> Vec<$crate::gpu::declare::Layout> {
            vec![$(<$name as $crate::gpu::declare::GpuStruct>::layout()),*]
        }
    };
}
pub(crate) use gpu_structs;

/// Defines the argument struct of each CUDA kernel named in `#[kernel(name)]`,
/// `#[repr(C, align(16))]` as the structs of [`gpu_structs`], and `kernels()`, their layouts in
/// order, from which build.rs writes each struct, the kernel's declaration and the locals its
/// body unpacks the members into. Only the CUDA backend's args.rs (and build.rs) use it.
#[cfg_attr(not(feature = "cuda"), allow(unused_macros))]
macro_rules! kernel_args {
    ($(
        $(#[doc = $doc:literal])*
        #[kernel($kernel:ident)]
        pub struct $name:ident {
            $($(#[doc = $member_doc:literal])* pub $member:ident: $ty:ty,)*
        }
    )*) => {
        $(
            $(#[doc = $doc])*
            #[repr(C, align(16))]
            #[derive(Debug)]
            pub struct $name {
                $($(#[doc = $member_doc])* pub $member: $ty,)*
            }

            $crate::gpu::declare::struct_layout!(
                $name [$($doc)*] { $([$($member_doc)*] $member: $ty),* }
            );

            impl $crate::gpu::declare::KernelArgs for $name {
                const KERNEL: &'static str = stringify!($kernel);
            }
        )*

        /// Each kernel's name and the layout of its argument struct, in order, for build.rs.
        #[allow(dead_code)]
        pub fn kernels() -> Vec<(&'static str, $crate::gpu::declare::Layout)> {
            vec![$((
                stringify!($kernel),
                <$name as $crate::gpu::declare::GpuStruct>::layout(),
            )),*]
        }
    };
}
#[cfg_attr(not(feature = "cuda"), allow(unused_imports))]
pub(crate) use kernel_args;

/// Defines `u32` and `f32` constants that the host and the kernels share, and `constants()`,
/// for build.rs.
macro_rules! gpu_constants {
    ($($(#[doc = $doc:literal])* pub const $name:ident: $ty:ty = $value:expr;)*) => {
        $($(#[doc = $doc])* pub const $name: $ty = $value;)*

        /// This module's shared constants, in order, for build.rs.
        #[allow(dead_code)]
        pub fn constants() -> Vec<$crate::gpu::declare::Constant> {
            vec![$($crate::gpu::declare::Constant {
                name: stringify!($name),
                value: $crate::gpu::declare::ConstantValue::from($name),
            }),*]
        }
    };
}
pub(crate) use gpu_constants;

/// `doc` (a Rust doc comment, a line per line) as comment lines, indented by `indent`.
fn comment(out: &mut String, doc: &str, indent: &str) {
    for line in doc.lines() {
        writeln!(out, "{indent}//{line}").unwrap();
    }
}

impl Ty {
    /// The CUDA type's name, where a name alone is wanted (pointer targets, array elements).
    fn cuda_name(&self) -> String {
        match self {
            Ty::Scalar(s) => s.cuda().to_string(),
            Ty::Array(element, 4) => match **element {
                Ty::Scalar(s) => match s.cuda_vec4() {
                    Some(v) => v.to_string(),
                    None => panic!("{self:?} has no CUDA vector type"),
                },
                _ => panic!("{self:?}: only arrays of scalars or vectors are supported"),
            },
            Ty::Struct(name, _) => name.to_string(),
            Ty::Array(..) | Ty::Pointer(..) => {
                panic!("{self:?} is supported as a member, not as an element or pointee")
            }
        }
    }

    /// An array of vectors or of structs.
    pub fn is_array_of_aggregates(&self) -> bool {
        matches!(self, Ty::Array(e, _) if matches!(**e, Ty::Array(..) | Ty::Struct(..)))
    }

    fn is_cuda_vector(&self) -> bool {
        matches!(self, Ty::Array(e, 4) if matches!(**e, Ty::Scalar(s) if s.cuda_vec4().is_some()))
    }

    /// The CUDA declaration of member `name`.
    fn cuda_member(&self, name: &str) -> String {
        match self {
            Ty::Array(element, n) if !self.is_cuda_vector() => {
                format!("{} {name}[{n}]", element.cuda_name())
            }
            Ty::Pointer(to, Access::Read) => format!("const {}* {name}", to.cuda_name()),
            Ty::Pointer(to, _) => format!("{}* {name}", to.cuda_name()),
            _ => format!("{} {name}", self.cuda_name()),
        }
    }

    /// The local `name` a kernel body takes member `name` of its arguments `args` into, as
    /// the kernel's parameter of that name would be: a copy, or for a pointer one with the
    /// qualifiers its access allows. A reference instead for an array, which no parameter can
    /// be, and for a struct that holds arrays of vectors or structs: its copy, indexed at run
    /// time, would go to local memory.
    fn cuda_local(&self, name: &str) -> String {
        let value = format!("(args).{name}");
        match self {
            Ty::Struct(t, true) => format!("const {t}& {name} = {value};"),
            Ty::Array(element, n) if !self.is_cuda_vector() => {
                format!("const {} (&{name})[{n}] = {value};", element.cuda_name())
            }
            Ty::Pointer(to, Access::Read) => {
                format!("const {}* __restrict__ {name} = {value};", to.cuda_name())
            }
            Ty::Pointer(to, Access::Write) => {
                format!("{}* __restrict__ {name} = {value};", to.cuda_name())
            }
            Ty::Pointer(to, Access::Aliased) => format!("{}* {name} = {value};", to.cuda_name()),
            _ => format!("{} {name} = {value};", self.cuda_name()),
        }
    }
}

/// The CUDA struct of `layout`, aligned as in Rust, with a `static_assert` of every member's
/// offset and of the size and alignment against Rust's.
fn cuda_struct(out: &mut String, layout: &Layout) {
    let name = layout.name;
    comment(out, layout.doc, "");
    writeln!(out, "struct __align__({}) {name} {{", layout.align).unwrap();
    for m in &layout.members {
        comment(out, m.doc, "    ");
        writeln!(out, "    {};", m.ty.cuda_member(m.name)).unwrap();
    }
    writeln!(out, "}};").unwrap();
    for m in &layout.members {
        writeln!(
            out,
            "static_assert(offsetof({name}, {0}) == {1}, \"{name}.{0} is at byte {1} in Rust\");",
            m.name, m.offset
        )
        .unwrap();
    }
    writeln!(
        out,
        "static_assert(sizeof({name}) == {0}, \"{name} is {0} bytes in Rust\");",
        layout.size
    )
    .unwrap();
    writeln!(
        out,
        "static_assert(alignof({name}) == {0}, \"{name} is aligned to {0} bytes in Rust\");\n",
        layout.align
    )
    .unwrap();
}

/// The CUDA header of `constants`, `structs` and the argument structs of `kernels`, after
/// `#include`s of `includes`. For each kernel `k` with arguments `KArgs`: the struct, the
/// declaration `extern "C" __global__ void k(KArgs args)`, which the kernel's definition must
/// match, and `K_ARGS(args)`, the statement that declares each member as a local of its name
/// (what the kernel's parameters were before it took one struct).
pub fn cuda_header(
    source: &str,
    includes: &[&str],
    constants: &[Constant],
    structs: &[Layout],
    kernels: &[(&str, Layout)],
) -> String {
    let mut out = format!(
        "// @generated by build.rs from {source}: do not edit, edit the Rust definitions.\n\
         #pragma once\n\n#include <cstddef>\n"
    );
    for include in includes {
        writeln!(out, "#include \"{include}\"").unwrap();
    }
    out.push('\n');
    for c in constants {
        writeln!(out, "{}", c.cuda()).unwrap();
    }
    if !constants.is_empty() {
        out.push('\n');
    }
    for layout in structs {
        cuda_struct(&mut out, layout);
    }
    for (kernel, layout) in kernels {
        cuda_struct(&mut out, layout);
        writeln!(
            out,
            "extern \"C\" __global__ void {kernel}({} args);",
            layout.name
        )
        .unwrap();
        let locals: Vec<String> = layout
            .members
            .iter()
            .map(|m| format!("    {}", m.ty.cuda_local(m.name)))
            .collect();
        let locals = locals.join(" \\\n");
        let locals = locals.strip_suffix(';').unwrap_or(&locals);
        writeln!(
            out,
            "#define {}_ARGS(args) \\\n{locals}\n",
            kernel.to_ascii_uppercase()
        )
        .unwrap();
    }
    out
}

/// A member of a WGSL struct: its name, type, offset in Rust's layout and doc comment.
#[derive(Debug, Clone, PartialEq)]
pub struct WgslField {
    pub name: String,
    pub ty: String,
    pub offset: usize,
    pub doc: &'static str,
}

fn no_wgsl_form(layout: &Layout, m: &Member) -> ! {
    panic!("{}.{}: {:?} has no WGSL form", layout.name, m.name, m.ty)
}

/// The WGSL members of `layout`: a scalar as itself, `[T; 2]` and `[T; 4]` of a scalar as
/// `vec2<T>` and `vec4<T>`, other arrays of a scalar as one scalar per element (`pad0`,
/// `pad1`, ...: a vec3 aligns to 16 bytes and uniform arrays want a 16-byte stride), arrays of
/// vec4 or of structs as arrays.
pub fn wgsl_fields(layout: &Layout) -> Vec<WgslField> {
    let mut fields = Vec::new();
    for m in &layout.members {
        let scalar = |s: Scalar| s.wgsl().unwrap_or_else(|| no_wgsl_form(layout, m));
        let mut push = |name: String, ty: String, offset: usize, doc: &'static str| {
            fields.push(WgslField {
                name,
                ty,
                offset,
                doc,
            })
        };
        match &m.ty {
            Ty::Scalar(s) => push(m.name.into(), scalar(*s).into(), m.offset, m.doc),
            Ty::Struct(t, _) => push(m.name.into(), t.to_string(), m.offset, m.doc),
            Ty::Array(element, n) => match (&**element, *n) {
                (Ty::Scalar(s), 2 | 4) => push(
                    m.name.into(),
                    format!("vec{n}<{}>", scalar(*s)),
                    m.offset,
                    m.doc,
                ),
                (Ty::Scalar(s), n) => {
                    for k in 0..n {
                        let doc = if k == 0 { m.doc } else { "" };
                        push(
                            format!("{}{k}", m.name),
                            scalar(*s).into(),
                            m.offset + 4 * k,
                            doc,
                        );
                    }
                }
                (Ty::Array(inner, 4), n) => match **inner {
                    Ty::Scalar(s) => {
                        let ty = format!("array<vec4<{}>, {n}>", scalar(s));
                        push(m.name.into(), ty, m.offset, m.doc)
                    }
                    _ => no_wgsl_form(layout, m),
                },
                (Ty::Struct(t, _), n) => {
                    push(m.name.into(), format!("array<{t}, {n}>"), m.offset, m.doc)
                }
                _ => no_wgsl_form(layout, m),
            },
            Ty::Pointer(..) => no_wgsl_form(layout, m),
        }
    }
    fields
}

/// The WGSL declarations of `constants` and `structs`, for the front of every stage family.
pub fn wgsl_declarations(source: &str, constants: &[Constant], structs: &[Layout]) -> String {
    let mut out = format!(
        "// @generated by build.rs from {source}: do not edit, edit the Rust definitions.\n\n"
    );
    for c in constants {
        writeln!(out, "{}", c.wgsl()).unwrap();
    }
    if !constants.is_empty() {
        out.push('\n');
    }
    for layout in structs {
        comment(&mut out, layout.doc, "");
        writeln!(out, "struct {} {{", layout.name).unwrap();
        for f in wgsl_fields(layout) {
            comment(&mut out, f.doc, "    ");
            writeln!(out, "    {}: {},", f.name, f.ty).unwrap();
        }
        writeln!(out, "}}\n").unwrap();
    }
    out
}
