// Input files are checked before they are opened: a folder, a named pipe, a
// socket or a device given where canopy reads a file is one clear error, and
// is never opened (reading a named pipe would wait for a writer forever).
#pragma once

#include <filesystem>
#include <string>

namespace canopy {

// What a path is, for messages: "a directory", "a named pipe (FIFO)",
// "a socket", "a character device", "a block device", "a regular file".
std::string file_type_name(std::filesystem::file_type type);

// Throws InputError unless `path` is a regular file this process may read:
// "PATH: no such file", "PATH: is a directory, not a WHAT file",
// "PATH: is a named pipe (FIFO), not a regular file" (a socket or a device
// alike), "PATH: cannot be read (permission denied)". Called by every reader
// before it opens the file, and by the commands before long work.
void check_input_path(const std::string& path, const char* what);

}  // namespace canopy
