"""The only package that imports cadquery/OCP: B-rep struts, fusing, export, CQ-editor API."""
