# SPDX-License-Identifier: BSD-3-Clause
add_executable(cknn-example concurrent_se3.cpp)
target_link_libraries(cknn-example PRIVATE cknn::cknn cknn_warnings)
