# The validation cases as backend-agnostic functions (lbm_cuda's gpu tests link this too).
add_library(rheo_lbm_validation STATIC validation.cpp)
target_include_directories(rheo_lbm_validation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rheo_lbm_validation PUBLIC rheo_lbm_common)
set_target_properties(rheo_lbm_validation PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rheo_lbm_validation PRIVATE ${RHEO_WARNINGS})
