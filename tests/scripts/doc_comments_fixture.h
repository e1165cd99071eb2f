#pragma once
// Input for the doc_comments.fixture test (tests/CMakeLists.txt): scripts/check_doc_comments.py
// must name exactly the seven declarations marked "undocumented" and none of the others.

#include <vector>

namespace fixture {

/// Documented struct.
struct Options {
  int documented_by_trailing = 0;  ///< documented
  int undocumented_field = 0;
  /// Documented, over two lines.
  void documented_multi_line(int a_parameter_with_a_long_name,
                             int another_parameter_with_a_long_name, int third);
  int undocumented_inline() const { return 1; }
  std::vector<int> undocumented_braced{1, 2};
};

enum class UndocumentedEnum { kA, kB };

class UndocumentedClass {
  int private_by_default_;

 public:
  /// Documented template.
  template <typename T>
  T documented_template();
  UndocumentedClass();

 private:
  struct Hidden {
    int hidden_field;
  };
};

/// Documented constant.
inline constexpr int kDocumented = 1;
int undocumented_function(int a);  // a plain comment does not count

}  // namespace fixture
