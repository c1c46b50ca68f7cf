"""Code generation: a checked :class:`design.Design` to the C99 flight library.

``codegen.generator`` renders the templates and writes ``firmware/generated/``;
``codegen.toolchain`` holds the compiler flag sets every build uses; ``codegen.mathlib``
the constants of the library's own sine, cosine and cube root.
"""
