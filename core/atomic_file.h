// Writes that never leave a half-written file under the final name: write to a temporary name in
// the same folder, then rename(2), which replaces the target atomically on POSIX file systems.
// A run killed mid-write leaves at most a ".<name>.vbl-tmp-<pid>" file beside the target and the
// old target (if any) untouched.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

namespace vbl {

// The temporary path used while writing `target` (same folder, hidden, unique to this process).
std::filesystem::path TemporaryPathFor(const std::filesystem::path& target);

// Calls write(temporary_path), then renames it onto target. Creates the parent folder. If write
// throws, the temporary is removed and the exception propagates; the target is untouched.
void WriteAtomically(const std::filesystem::path& target,
                     const std::function<void(const std::string& temporary_path)>& write);

// Writes text (a JSON file, a report) atomically.
void WriteTextAtomically(const std::filesystem::path& target, const std::string& text);

// Removes temporaries left in `folder` by processes that no longer exist; returns how many.
int RemoveStaleTemporaries(const std::filesystem::path& folder);

}  // namespace vbl
