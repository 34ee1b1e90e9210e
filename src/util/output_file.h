// Output files are replaced whole or not at all: bytes go to a temporary file
// beside the target, which is renamed over it only once everything is written.
// A failed or interrupted write leaves an existing file as it was.
#pragma once

#include <string>
#include <string_view>

namespace canopy {

// Writes `bytes` to `path` atomically (same-directory temporary, then
// rename). Throws InputError naming the file and the reason.
void write_file_atomically(const std::string& path, std::string_view bytes);

// Throws InputError unless `path` could be written: its folder exists and is
// a writable directory (not a regular file or a named pipe), and `path` itself,
// if it exists, is a regular file (not a directory, a named pipe, a socket or
// a device). Called before long work so that a typo in --out fails at once,
// not after the render.
void check_output_path(const std::string& path, const char* what);

// Makes the directory `dir` (and its missing parents) for `what` files, or
// throws InputError naming it: when it, or the nearest of its parents that
// exists, is not a directory, or it cannot be created.
void make_output_folder(const std::string& dir, const char* what);

}  // namespace canopy
